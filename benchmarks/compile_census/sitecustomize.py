"""Logs every XLA compile of this process, for ``benchmarks/suite_compiles.py``.

Python imports this module at start-up when its folder is on ``PYTHONPATH``; with
``JVTRACK_COMPILE_LOG`` set to a folder, it wraps ``jax._src.compiler.compile_or_get_cached``
as jax's compiler module is first imported (jax itself is not imported here) and appends one
JSON line per compile to ``<folder>/<pid>.jsonl``: jax's persistent-cache key of the program,
the module's name, the wall seconds of the compile (or of the load from the persistent cache)
and when it ended, the pytest test running (``PYTEST_CURRENT_TEST``) and the process's command
line.
"""
import importlib.abc
import importlib.util
import json
import os
import sys
import time

_LOG = os.environ.get("JVTRACK_COMPILE_LOG")


def _wrap(compiler) -> None:
    compile_or_get_cached = compiler.compile_or_get_cached

    def logged(backend, computation, devices, compile_options, *args, **kwargs):
        start = time.perf_counter()
        executable = compile_or_get_cached(backend, computation, devices, compile_options, *args,
                                           **kwargs)
        seconds = time.perf_counter() - start
        from jax._src import compilation_cache

        record = {
            "key": compilation_cache.get_cache_key(computation, devices, compile_options, backend),
            "module": str(computation.operation.attributes["sym_name"]).strip('"'),
            "seconds": seconds,
            "end": time.time(),
            "test": os.environ.get("PYTEST_CURRENT_TEST", "").rsplit(" (", 1)[0],
            "argv": " ".join(sys.argv)[:200],
        }
        with open(os.path.join(_LOG, f"{os.getpid()}.jsonl"), "a") as log:
            log.write(json.dumps(record) + "\n")
        return executable

    compiler.compile_or_get_cached = logged


class _WrapOnImport(importlib.abc.MetaPathFinder):
    """Finds ``jax._src.compiler`` with the other finders and wraps it once it has run."""

    def find_spec(self, name, path, target=None):
        if name != "jax._src.compiler":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        exec_module = spec.loader.exec_module

        def exec_and_wrap(module):
            exec_module(module)
            _wrap(module)

        spec.loader.exec_module = exec_and_wrap
        return spec


if _LOG:
    os.makedirs(_LOG, exist_ok=True)
    sys.meta_path.insert(0, _WrapOnImport())
