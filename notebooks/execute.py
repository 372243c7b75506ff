"""Execute notebooks top to bottom and store them with their outputs.

    python notebooks/execute.py notebooks/01_tracking.ipynb [...]   # rewrite in place, outputs kept
    python notebooks/execute.py --cwd . notebooks/01_tracking.ipynb  # run from another folder

Each notebook runs in a fresh ``python3`` kernel of the running interpreter, by default with its
own folder as the working directory, as Jupyter starts it; the notebooks find the shared data by
:mod:`jvtrack.shared_data`'s rule, so they run from any folder inside a checkout. The test suite
(``tests/notebooks/test_notebooks.py``) runs them through :func:`execute`.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

CELL_TIMEOUT_S = 600


def execute(path: Path, *, cwd: Path | None = None) -> nbformat.NotebookNode:
    """The notebook at ``path`` executed with the working directory ``cwd`` (default: the
    notebook's own folder); raises on a failing cell."""
    path = Path(path)
    folder = Path(cwd) if cwd is not None else path.resolve().parent
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                            resources={"metadata": {"path": str(folder)}})
    client.execute()
    return nb


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("notebooks", nargs="+", type=Path)
    parser.add_argument("--cwd", type=Path, default=None,
                        help="working directory of the kernel (default: each notebook's folder)")
    args = parser.parse_args(argv)
    for path in args.notebooks:
        print(f"executing {path} ...", file=sys.stderr)
        nbformat.write(execute(path, cwd=args.cwd), path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
