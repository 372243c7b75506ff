"""The mkdocs hook that generates the site's pages from the code and the benchmarks' JSON.

- API reference: a page per module of the package tree (``reference/...``), found from
  ``setup.py``'s ``SOURCE_ROOTS`` (the folders that install under ``jvtrack``), rendered by
  mkdocstrings. griffe reads sources statically from a folder, so the hook lays the installed
  tree out under ``build/docs-api-tree`` (``kernels/`` as ``jvtrack/kernels`` and so
  on); a new or renamed module appears without editing the docs.
- Dissertation map: ``dissertation-map.md`` from the docstrings' citations (``dissertation.py``).
- Results: each ``<!-- results: NAME -->`` line in a page is replaced by the tables of
  ``docs/results/NAME.json`` (``results.py``; the README's table comes from the same code).
- Navigation: the ``reference/index.md`` and ``decisions/index.md`` entries of ``nav`` become
  sections holding every generated reference page and every decision record.
"""
from __future__ import annotations

import ast
import re
import shutil
import sys
from pathlib import Path

from mkdocs.structure.files import File

sys.path.insert(0, str(Path(__file__).resolve().parent))
import dissertation  # noqa: E402
import results  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TREE = ROOT / "build" / "docs-api-tree"  # mkdocs.yml's mkdocstrings paths
RESULTS = re.compile(r"^<!-- results: ([\w-]+) -->$", re.MULTILINE)
DECISION_LIST = "<!-- decision list -->"


def source_roots() -> dict[str, Path]:
    """``{import name: folder}`` of ``setup.py``'s ``SOURCE_ROOTS`` (read, not run)."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
                getattr(t, "id", None) == "SOURCE_ROOTS" for t in node.targets):
            return {k: ROOT / v for k, v in ast.literal_eval(node.value).items()}
    raise ValueError("setup.py: no SOURCE_ROOTS mapping")


def modules() -> dict[str, Path]:
    """``{dotted module name: file}`` of every public module below the source roots (a package
    is its ``__init__.py``; folders without one and names starting with ``_`` are left out)."""
    roots = source_roots()
    found = {}
    for name, folder in roots.items():
        for path in sorted(folder.rglob("*.py")):
            rel = path.relative_to(folder).with_suffix("")
            parts = list(rel.parts)
            if any(not (folder.joinpath(*parts[:i]) / "__init__.py").is_file()
                   for i in range(len(parts))):
                continue  # not inside a package (a stray script or data folder)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            elif parts[-1].startswith("_"):
                continue
            found[".".join([name, *parts])] = path
    return found


def _python_only(folder, names):
    """``shutil.copytree``'s ignore: everything but subfolders and Python sources."""
    return [n for n in names if n == "__pycache__"
            or not (n.endswith(".py") or Path(folder, n).is_dir())]


def _lay_out_tree() -> None:
    """``TREE/jvtrack/...``: the installed layout, each root folder's sources copied into place
    (copies, not links: griffe resolves a link and would look for subpackages beside its
    target)."""
    shutil.rmtree(TREE, ignore_errors=True)
    for name, folder in sorted(source_roots().items(), key=lambda kv: kv[0].count(".")):
        shutil.copytree(folder, TREE.joinpath(*name.split(".")), ignore=_python_only,
                        dirs_exist_ok=True)


def _page(module: str) -> str:
    parts = module.split(".")
    return "reference/" + "/".join(parts) + ".md"


def _reference_nav(mods: list[str]) -> list:
    """Nested nav: a package's page first, then its modules and subpackages."""
    children: dict[str, list[str]] = {}
    for m in mods:
        parent = m.rpartition(".")[0]
        children.setdefault(parent, []).append(m)

    def entry(m: str):
        if m in children:
            return {m.rpartition(".")[2]: [_page(m)] + [entry(c) for c in children[m]]}
        return {m.rpartition(".")[2]: _page(m)}

    return ["reference/index.md"] + [entry(m) for m in children.get("", [])]


def _decisions_nav(docs_dir: Path) -> list:
    pages = sorted(p for p in (docs_dir / "decisions").glob("*.md") if p.name != "index.md")
    return ["decisions/index.md"] + [f"decisions/{p.name}" for p in pages]


def _expand_nav(nav, replacements: dict[str, list]):
    out = []
    for item in nav:
        if isinstance(item, dict):
            (title, value), = item.items()
            if isinstance(value, str) and value in replacements:
                out.append({title: replacements[value]})
            elif isinstance(value, list):
                out.append({title: _expand_nav(value, replacements)})
            else:
                out.append(item)
        else:
            out.append(item)
    return out


def on_startup(command, dirty):
    """Lay the tree out before any plugin's ``on_config``: mkdocstrings resolves its ``paths``
    (``build/docs-api-tree``) when it starts, and falls back to the repository root, where
    ``jvtrack`` lacks its ``kernels``, ``networks`` and ``calibration``, if the folder is
    missing."""
    _lay_out_tree()


def on_config(config):
    docs_dir = Path(config["docs_dir"])
    if config["nav"]:
        config["nav"] = _expand_nav(config["nav"], {
            "reference/index.md": _reference_nav(sorted(modules())),
            "decisions/index.md": _decisions_nav(docs_dir),
        })
    return config


def _reference_index(mods: dict[str, Path]) -> str:
    lines = ["# API reference", "",
             "One page per module, generated from the docstrings when the site is built.", ""]
    for m in sorted(mods):
        tree = ast.parse(mods[m].read_text(encoding="utf-8"))
        summary = (ast.get_docstring(tree) or "").strip().split("\n\n")[0].replace("\n", " ")
        lines.append(f"- [`{m}`]({_page(m).removeprefix('reference/')}): {summary}")
    return "\n".join(lines) + "\n"


def on_files(files, config):
    mods = modules()
    for m in sorted(mods):
        files.append(File.generated(config, _page(m), content=f"::: {m}\n"))
    files.append(File.generated(config, "reference/index.md", content=_reference_index(mods)))
    files.append(File.generated(config, "dissertation-map.md",
                                content=dissertation.map_page(mods)))
    return files


def _decision_list(docs_dir: Path) -> str:
    """A link per decision record, titled by its first heading."""
    lines = []
    for page in _decisions_nav(docs_dir)[1:]:
        first = (docs_dir / page).read_text(encoding="utf-8").split("\n", 1)[0]
        lines.append(f"1. [{first.removeprefix('# ').strip()}]({page.removeprefix('decisions/')})")
    return "\n".join(lines)


def on_page_markdown(markdown, page, config, files):
    docs_dir = Path(config["docs_dir"])
    if DECISION_LIST in markdown:
        markdown = markdown.replace(DECISION_LIST, _decision_list(docs_dir))
    return RESULTS.sub(lambda m: results.render(m.group(1), docs_dir / "results"), markdown)

