"""Execute notebooks top to bottom and store them with their outputs.

    python notebooks/execute.py notebooks/01_tracking.ipynb [...]   # rewrite in place, outputs kept

Each notebook runs with the repository root as its working directory (so ``../shared/data`` is
the shared data), in a fresh ``python3`` kernel of the running interpreter. The test suite
(``tests/notebooks/test_notebooks.py``) runs them the same way, through :func:`execute`.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
CELL_TIMEOUT_S = 600


def execute(path: Path) -> nbformat.NotebookNode:
    """The notebook at ``path`` executed from the repository root (raises on a failing cell)."""
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                            resources={"metadata": {"path": str(ROOT)}})
    client.execute()
    return nb


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("notebooks", nargs="+", type=Path)
    args = parser.parse_args(argv)
    for path in args.notebooks:
        print(f"executing {path} ...", file=sys.stderr)
        nbformat.write(execute(path), path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
