"""The context of one benchmark run, written beside its numbers by every ``--json`` option.

A benchmark calls :func:`start` before its work and :func:`write` after it; the file holds
``{"run": {...}, "results": {...}}`` where ``run`` says when and where the numbers were
measured (date, command, versions, CPU count, the load average at start and end), so that a page
generated from the file (``docs/results/``) can say how loaded the machine was. Accuracy does not
depend on the load; speed does, so a page compares speeds only as ratios within one run.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import sys
from importlib import metadata
from pathlib import Path

# distributions whose versions a run records when installed
VERSIONED = ("jax", "jaxlib", "numpy", "opencv-contrib-python-headless", "opencv-python-headless",
             "pycolmap", "pyceres", "scipy")


def _versions() -> dict[str, str]:
    found = {}
    for name in VERSIONED:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return found


def start() -> dict:
    """The run's context so far: date, command, versions, CPU count, load average at start."""
    return {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "command": "python " + " ".join(
            [Path(sys.argv[0]).as_posix()] + [a for a in sys.argv[1:]]),
        "versions": _versions(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "load_start": [round(x, 2) for x in os.getloadavg()],
    }


def write(path: str | os.PathLike, run: dict, results: dict) -> None:
    """Write ``{"run": run + load at end, "results": results}`` to ``path`` as JSON."""
    run = {**run, "load_end": [round(x, 2) for x in os.getloadavg()]}
    Path(path).write_text(json.dumps({"run": run, "results": results}, indent=1) + "\n")
