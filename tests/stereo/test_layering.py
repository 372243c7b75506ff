"""Imports run one way: the pose stream (jvtrack.server) sits above the stereo pipeline, which
never imports it."""
import os
import pkgutil
import subprocess
import sys

import jvtrack.stereo


def test_no_stereo_module_imports_the_server():
    names = sorted(f"jvtrack.stereo.{m.name}"
                   for m in pkgutil.iter_modules(jvtrack.stereo.__path__))
    assert "jvtrack.stereo.pipeline" in names and "jvtrack.stereo.track" in names
    # a fresh interpreter: this test session has imported the server already
    code = ("import importlib, sys\n"
            f"for name in {names!r}:\n"
            "    importlib.import_module(name)\n"
            "print(sorted(m for m in sys.modules if m.startswith('jvtrack.server')))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "JAX_PLATFORMS": "cpu"})
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]", done.stdout
