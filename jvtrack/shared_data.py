"""Where the project's development data is: one rule for notebooks, tests, benchmarks and docs.

The shared data (``tracking/``, ``train/``, ``calibration/``, ``bal/``, ``sfm/``; research use,
never part of the repository) is found as follows:

1. the folder named by the environment variable ``JVTRACK_DATA``, when it is set;
2. else ``shared/data`` in the first folder, from the current working directory upwards, that has
   one (a checkout's ``../shared/data`` from its root, ``notebooks/`` or ``tests/``);
3. else the same search upwards from this package's own folder (an editable install).

``find()`` returns the folder or ``None``; ``path(*parts)`` joins parts below it and raises a
``FileNotFoundError`` that names the rule when the data or the part is missing.
"""
from __future__ import annotations

import os
from pathlib import Path

ENV = "JVTRACK_DATA"


def _search_upwards(start: Path) -> Path | None:
    for folder in (start, *start.parents):
        candidate = folder / "shared" / "data"
        if candidate.is_dir():
            return candidate
    return None


def find() -> Path | None:
    """The shared data folder by the rule above, or ``None`` when there is none."""
    named = os.environ.get(ENV)
    if named:
        folder = Path(named).expanduser()
        return folder if folder.is_dir() else None
    return (_search_upwards(Path.cwd().resolve())
            or _search_upwards(Path(__file__).resolve().parent))


def path(*parts: str) -> Path:
    """``find() / parts``, which must exist; else a ``FileNotFoundError`` naming what is missing.

    Example: ``shared_data.path("tracking", "Crossing")``."""
    root = find()
    if root is None:
        where = (f"${ENV}={os.environ[ENV]!r} is not a folder" if os.environ.get(ENV) else
                 f"no shared/data in {Path.cwd()} or a folder above it (set ${ENV})")
        raise FileNotFoundError(f"shared data not found: {where}")
    target = root.joinpath(*parts)
    if not target.exists():
        raise FileNotFoundError(f"{target}: not in the shared data at {root}")
    return target
