"""Every notebook in notebooks/ runs top to bottom, and is stored small and with its outputs.

Each notebook runs from its own folder, as Jupyter starts its kernel; one short notebook that
reads the shared data (04_bundle_adjustment) runs from the repository root as well, so both
working folders are tested without running every notebook twice (they are among the suite's
slowest tests). Both find the data by :mod:`jvtrack.shared_data`'s rule.
"""
import importlib.util
import os
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
FROM_ROOT = ROOT / "notebooks" / "04_bundle_adjustment.ipynb"  # short, and reads shared data
MAX_BYTES = 1_500_000  # images at modest resolution, no embedded videos


def _execute_module():
    spec = importlib.util.spec_from_file_location("notebook_execute", ROOT / "notebooks" / "execute.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_is_stored_small_with_outputs(path):
    assert path.stat().st_size <= MAX_BYTES, f"{path.name}: {path.stat().st_size} bytes"
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code" and c.source.strip()]
    assert code, f"{path.name} has no code"
    unexecuted = [i for i, c in enumerate(code) if c.execution_count is None]
    assert not unexecuted, f"{path.name}: code cells {unexecuted} stored without running"
    for cell in code:
        for out in cell.get("outputs", []):
            assert not any(k.startswith("video/") for k in out.get("data", {})), path.name
            assert out.get("output_type") != "error", f"{path.name} was stored with an error"


def test_every_notebook_says_how_it_finds_the_data():
    """The first markdown cell of a notebook that reads shared data names the rule."""
    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
        if "shared_data" in code:
            first = next(c.source for c in nb.cells if c.cell_type == "markdown")
            assert "jvtrack.shared_data" in first, path.name
        assert "../shared" not in code, f"{path.name} builds a shared-data path by hand"


@pytest.mark.parametrize(
    "path, cwd",
    [(p, p.parent) for p in NOTEBOOKS] + [(FROM_ROOT, ROOT)],
    ids=[f"{p.name}-own-folder" for p in NOTEBOOKS] + [f"{FROM_ROOT.name}-root"],
)
def test_notebook_runs(path, cwd, monkeypatch, shared_data):
    shared_data()  # skips, naming the rule, without the shared data
    monkeypatch.setenv("JAX_PLATFORMS", os.environ.get("JAX_PLATFORMS", "cpu"))
    _execute_module().execute(path, cwd=cwd)
