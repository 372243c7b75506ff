"""The README and the docs site: every Python example runs, the README's results table is the one
generated from the committed JSON, and the generated pages find the package and its citations.

Examples run page by page, each page's ``python`` blocks in order in one namespace (as a reader
runs them), from the repository root. A page whose examples read the shared data
(``jvtrack.shared_data``) is skipped, with the rule that finds the data, when it is absent.
"""
import importlib.util
import re
import sys
from pathlib import Path

import pytest

from jvtrack import shared_data

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
HOOKS = DOCS / "hooks"
FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def _hook(name: str):
    """A module of ``docs/hooks`` (not a package: mkdocs loads the hook by its path)."""
    spec = importlib.util.spec_from_file_location(f"docs_hooks_{name}", HOOKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(HOOKS))  # the hooks import each other by name, as mkdocs runs them
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(HOOKS))
    return module


def _pages() -> list[Path]:
    pages = [REPO / "README.md"] + sorted(p for p in DOCS.rglob("*.md") if HOOKS not in p.parents)
    return [p for p in pages if FENCE.search(p.read_text())]


def test_pages_with_examples_are_found():
    names = {p.relative_to(REPO).as_posix() for p in _pages()}
    assert {"README.md", "docs/tracking.md", "docs/calibration.md", "docs/stereo.md"} <= names


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.relative_to(REPO).as_posix())
def test_python_examples_run(page, monkeypatch, capsys):
    blocks = FENCE.findall(page.read_text())
    if any("shared_data" in b for b in blocks) and shared_data.find() is None:
        pytest.skip(f"{page.relative_to(REPO)}: its examples read the shared data, which is "
                    f"absent (set ${shared_data.ENV} or put it in ../shared/data)")
    monkeypatch.chdir(REPO)
    namespace = {"__name__": "__docs_example__"}
    for i, block in enumerate(blocks):
        code = compile(block, f"{page.relative_to(REPO)} (python block {i + 1})", "exec")
        exec(code, namespace)  # noqa: S102 - running the documented examples is the test
    assert capsys.readouterr().out, f"{page}: its examples print nothing to check by eye"


def test_readme_results_table_is_generated_from_the_committed_json():
    results = _hook("results")
    text = (REPO / "README.md").read_text()
    block = results.readme_block()
    assert block in text, ("README.md's results table differs from docs/results/trackers.json: "
                           "run python docs/hooks/results.py")
    methods = results.load("trackers")["results"]["methods"]
    for method in ("color", "vote", "concept", "CSRT"):  # the table holds the run's numbers
        assert f"{methods[method]['mean']['auc']:.3f}" in block


def test_readme_is_short():
    assert len((REPO / "README.md").read_text().splitlines()) <= 250


def test_every_results_json_renders():
    results = _hook("results")
    names = sorted(p.stem for p in (DOCS / "results").glob("*.json"))
    assert "trackers" in names
    for name in names:
        assert results.context(results.load(name)["run"]) in results.render(name)
    for marker in re.findall(r"^<!-- results: ([\w-]+) -->$", (DOCS / "results.md").read_text(),
                             re.M):
        assert marker in names, f"docs/results.md renders {marker}.json, which is not committed"


def test_reference_pages_cover_every_source_root():
    site = _hook("site")
    modules = site.modules()
    for name in ("jvtrack.api", "jvtrack.kernels.boxes", "jvtrack.networks.efficientnet",
                 "jvtrack.calibration.bundle", "jvtrack.trackers.color", "jvtrack.stereo.tip"):
        assert name in modules
    assert modules["jvtrack.kernels"] == REPO / "kernels" / "__init__.py"
    assert not any(part.startswith("_") for m in modules for part in m.split("."))


def test_citations_are_read_as_the_convention_says():
    d = _hook("dissertation")
    eq, sec = (lambda n: d.Citation("equation", n)), (lambda n: d.Citation("section", n))
    assert d.citations("the rotation M (3.19)") == {eq("3.19")}
    assert d.citations("(eqs. 4.3, 4.4; 5.2.1)") == {eq("4.3"), eq("4.4"), sec("5.2.1")}
    assert d.citations("(dissertation 6.4, 6.6)") == {sec("6.4"), sec("6.6")}
    assert d.citations("Track one frame (4.2.3-4.2.5).") == {sec("4.2.3"), sec("4.2.4"),
                                                               sec("4.2.5")}
    assert d.citations("(5.3-5.6)") == {eq("5.3"), eq("5.4"), eq("5.5"), eq("5.6")}
    # values, not citations: a bare number, a group that holds other words, chapter 2
    assert d.citations("ladybug's mean track is 4.1, within (4.5 px); window 2.8") == set()


def test_the_map_lists_the_code_that_cites_an_equation():
    site, d = _hook("site"), _hook("dissertation")
    modules = site.modules()
    cited = d.cited_by(modules)
    score = cited[d.Citation("equation", "4.3")]
    assert d.Citer("jvtrack.trackers.trackability", "score", True) in score
    page = d.map_page(modules)
    assert "[`trackers.trackability.score`][jvtrack.trackers.trackability.score]" in page
