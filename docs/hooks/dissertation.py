"""The map from the dissertation's sections and equations to the code that cites them.

The citations are read from the docstrings of every module, class and function of the package
(``ast``, nothing imported), so a renamed or new module appears without editing the docs. The
reading of a citation, which is the convention for docstrings:

- ``(4.3)``, ``(4.3, 4.4)``, ``eq. 4.3``, ``eqs. 4.3, 4.4``, ``equation 4.3``: equations (a
  two-part number in a parenthesized group of citations, or after "eq."/"equation");
- ``4.2.3`` (any three-part number), ``section 6.6``, ``dissertation 7.3.1``,
  ``(dissertation 6.4, 6.6)``: sections; a bare two-part number (``the 6.6 distribution``) is
  not read as a citation, since it may be a value;
- a range ``4.2.3-4.2.5`` or ``(5.3-5.6)`` stands for every number between its ends.

Only chapters 3 to 7 count (``2.8`` in a docstring is a window ratio, not a citation).
"""
from __future__ import annotations

import ast
import re
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple

# the sections of chapters 3.4-7 (the dissertation's table of contents; its "2.2.1" is 5.2.1)
SECTIONS = {
    "3.4": "Camera Geometry",
    "3.4.1": "Camera Calibration",
    "3.4.2": "Bundle Adjustment",
    "3.4.3": "Epipolar Geometry",
    "4": "Efficient Tracking with Distinctive Target Colors and Silhouette",
    "4.1": "Introduction",
    "4.2": "Methodology",
    "4.2.1": "Distinctive Target Colors and Target Model",
    "4.2.2": "Model Checking and Initialization",
    "4.2.3": "Target Tracking and Segmentation",
    "4.2.4": "Tracking Evaluation and Model Updating",
    "4.2.5": "Lost Targets and Re-detection",
    "4.3": "Experiment",
    "4.3.1": "Experimental Setup",
    "4.3.2": "Tracking Performance",
    "4.4": "Conclusion",
    "5": "Unique Feature Vote Tracking",
    "5.1": "Introduction",
    "5.2": "Methodology",
    "5.2.1": "Unique Target Representation",
    "5.2.2": "Target Center Voting",
    "5.2.3": "Target Tracking",
    "5.2.4": "Representation Update",
    "5.3": "Experiments",
    "5.3.1": "Experimental Setup",
    "5.3.2": "Experimental Result",
    "5.4": "Discussion and Conclusion",
    "6": "Deep Learning based Tracking",
    "6.1": "Introduction",
    "6.2": "Object Deep Concept",
    "6.2.1": "Classification on Unknown Target",
    "6.2.2": "The Target Concept",
    "6.3.3": "Heat Map for Target Localization Prediction",
    "6.4": "The Localization Network",
    "6.5": "Deep Concept Tracking",
    "6.6": "Experiment",
    "6.6.1": "Experimental Setup",
    "6.6.2": "Experimental Results",
    "6.7": "Conclusion",
    "7": "Augmented Reality for Surgical Training and Navigation",
    "7.1": "Introduction",
    "7.2": "The Augmented Reality and HoloLens",
    "7.3": "System Component",
    "7.3.1": "Registration",
    "7.3.2": "Tracking Module",
    "7.3.3": "Virtual model and scenario displaying",
    "7.4": "Experiment",
    "7.4.1": "The Medical Training",
    "7.4.2": "The Surgical Navigation",
    "7.4.3": "Localization Precision",
    "7.5": "Conclusion",
}

# the equations of chapters 3.4-7: (section it is in, what it says)
EQUATIONS = {
    "3.16": ("3.4.1", "pinhole projection, x"),
    "3.17": ("3.4.1", "pinhole projection, y"),
    "3.18": ("3.4.1", "object to camera coordinates, x_o = R x_p + T"),
    "3.19": ("3.4.1", "rotation matrix M(omega, phi, kappa)"),
    "3.20": ("3.4.1", "collinearity equations"),
    "3.21": ("3.4.1", "radial distortion k1, k2, k3"),
    "3.22": ("3.4.1", "tangential distortion p1, p2"),
    "3.23": ("3.4.2", "the observation function G of bundle adjustment"),
    "3.24": ("3.4.2", "its linearization"),
    "3.25": ("3.4.2", "the linearized system"),
    "3.26": ("3.4.2", "A X = L"),
    "3.27": ("3.4.2", "normal equations A^T A X = A^T L"),
    "3.28": ("3.4.2", "their least-squares solution"),
    "4.1": ("4.2.1", "color likelihood vote V(c)"),
    "4.2": ("4.2.1", "color model histogram H(b)"),
    "4.3": ("4.2.2", "track-ability score (S_t - S_b) / S_x"),
    "4.4": ("4.2.2", "track-ability verdict, thresholds 0.5 and 0.2"),
    "4.5": ("4.2.3", "short- and long-time confidence values"),
    "4.6": ("4.2.3", "corrected long-time confidence"),
    "4.7": ("4.2.4", "performance measure Lambda"),
    "4.8": ("4.2.4", "model update with Lambda as learning factor"),
    "5.1": ("5.2", "cell distinctiveness d(C)"),
    "5.2": ("5.2", "unique cells, d(C) > theta_u"),
    "5.3": ("5.2.2", "center vote score"),
    "5.4": ("5.2.2", "voted center, arg max of the score"),
    "5.5": ("5.2.2", "Gaussian-weighted score"),
    "5.6": ("5.2.2", "the Gaussian weight"),
    "5.7": ("5.2.2", "cell trust, size ratio against theta_h and theta_l"),
    "5.8": ("5.2.3", "confidence map"),
    "5.9": ("5.2.3", "maximum a posteriori state"),
    "5.10": ("5.2.4", "performance measure Lambda"),
    "5.11": ("5.2.4", "representation update"),
    "6.1": ("6.2.2", "a class's FC weights W^n"),
    "6.2": ("6.2.2", "the target concept, sum of a_n W^n"),
    "6.3": ("6.2.2", "class activation heat map H^n"),
    "6.4": ("6.2.2", "heat-map score (V_inside - V_outside) / V"),
    "6.5": ("6.3.3", "rescaled score (S + 0.5) 2/3"),
    "6.6": ("6.4", "Laplace distribution of the training motion"),
    "6.7": ("6.5", "concept update with rate a"),
    "7.1": ("7.3.2", "threshold theta_A"),
    "7.2": ("7.3.2", "main color of a blob"),
    "7.3": ("7.3.2", "intensity-weighted LED center"),
    "7.4": ("7.3.2", "center of the three LEDs"),
    "7.5": ("7.3.2", "holder normal T, a cross product"),
    "7.6": ("7.3.2", "unit normal T / norm(T)"),
    "7.7": ("7.3.2", "tip = center + D T / norm(T)"),
}

_NUMBER = r"(?<![\w.])[3-7]\.\d+(?:\.\d+)?(?![\w]|\.\d)"
_LIST = rf"((?:{_NUMBER}(?:\s*(?:,|;|and)\s*)?)+)"
_RANGE = re.compile(rf"({_NUMBER})\s*[-\u2013]\s*({_NUMBER})")
_EQUATION_WORDS = re.compile(rf"\b(?:eqs?\.|equations?)\s*\(?{_LIST}", re.IGNORECASE)
_SECTION_WORDS = re.compile(rf"(?:\bsections?|\bsec\.|\bdissertation(?:'s)?|\u00a7)\s*{_LIST}",
                            re.IGNORECASE)
_GROUP = re.compile(r"\(([^()]*)\)")
# what a parenthesized group may hold besides numbers to count as citations only
_FILLER = re.compile(r"[-\u2013,;\s]|\b(?:and|with|see|eqs?\.|equations?|dissertation|"
                     r"sections?|sec\.)", re.IGNORECASE)


class Citation(NamedTuple):
    kind: str  # "equation" or "section"
    number: str  # "4.3"


class Citer(NamedTuple):
    """An object whose docstring cites the dissertation."""

    module: str  # dotted module name
    qualname: str  # "" for the module itself, else "Class.method" or "function"
    public: bool  # rendered in the API reference (no leading underscore on the way)


def _key(number: str) -> tuple[int, ...]:
    return tuple(int(p) for p in number.split("."))


def _expand(low: str, high: str) -> list[str]:
    """The numbers from ``low`` to ``high`` with the same parent (``4.2.3-4.2.5``)."""
    a, b = _key(low), _key(high)
    if len(a) != len(b) or a[:-1] != b[:-1] or b[-1] < a[-1] or b[-1] - a[-1] > 20:
        return [low, high]
    parent = ".".join(str(p) for p in a[:-1])
    return [f"{parent}.{i}" for i in range(a[-1], b[-1] + 1)]


def citations(text: str) -> set[Citation]:
    """The dissertation's sections and equations that ``text`` cites (reading as above)."""
    text = _RANGE.sub(lambda m: ", ".join(_expand(m.group(1), m.group(2))), text)
    found: set[Citation] = set()
    for match in _EQUATION_WORDS.finditer(text):
        found.update(Citation("equation", n) for n in re.findall(_NUMBER, match.group(1)))
    for match in _SECTION_WORDS.finditer(text):
        found.update(Citation("section", n) for n in re.findall(_NUMBER, match.group(1)))
    for match in _GROUP.finditer(text):
        group = match.group(1)
        numbers = re.findall(_NUMBER, group)
        if not numbers or _FILLER.sub("", re.sub(_NUMBER, "", group)):
            continue  # not a group of citations only ("(within 4.5 px)")
        sections = re.search(r"dissertation|section|sec\.", group, re.IGNORECASE)
        for n in numbers:
            two_level = len(_key(n)) == 2
            found.add(Citation("equation" if two_level and not sections else "section", n))
    found.update(Citation("section", n) for n in re.findall(_NUMBER, text) if len(_key(n)) == 3)
    return {c for c in found if (c.number in EQUATIONS if c.kind == "equation"
                                 else c.number in SECTIONS)}


def _docstrings(tree: ast.Module):
    """(qualname, public, docstring) of the module and its classes, functions and methods."""
    yield "", True, ast.get_docstring(tree) or ""
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            public = not node.name.startswith("_")
            yield node.name, public, ast.get_docstring(node) or ""
            if isinstance(node, ast.ClassDef):
                for inner in node.body:
                    if isinstance(inner, (ast.FunctionDef, ast.AsyncFunctionDef)):
                        yield (f"{node.name}.{inner.name}",
                               public and not inner.name.startswith("_"),
                               ast.get_docstring(inner) or "")


def cited_by(modules: dict[str, Path]) -> dict[Citation, list[Citer]]:
    """For each citation, the objects of ``modules`` (``{dotted name: file}``) citing it."""
    out: dict[Citation, list[Citer]] = defaultdict(list)
    for name, path in sorted(modules.items()):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for qualname, public, doc in _docstrings(tree):
            for citation in citations(doc):
                out[citation].append(Citer(name, qualname, public))
    return out


def _link(citer: Citer) -> str:
    """An autorefs link to the object's reference entry (its module's for a private one)."""
    if citer.qualname and citer.public:
        full = f"{citer.module}.{citer.qualname}"
        return f"[`{full.removeprefix('jvtrack.')}`][{full}]"
    shown = citer.module.removeprefix("jvtrack.")
    suffix = f" (`{citer.qualname}`)" if citer.qualname else ""
    return f"[`{shown}`][{citer.module}]{suffix}"


def _cell(citers: list[Citer]) -> str:
    return ", ".join(_link(c) for c in citers) if citers else "-"


def map_page(modules: dict[str, Path]) -> str:
    """The Markdown of the map page: sections, then equations, each with its citers."""
    cites = cited_by(modules)
    lines = [
        "# Dissertation map",
        "",
        "Where the dissertation's sections and equations (chapters 3.4-7) are implemented. The",
        "page is generated when the site is built, from the citations in the docstrings, so it",
        "follows the code: `(4.3)`, `eq. 4.3` and `eqs. 4.3, 4.4` cite equations; `4.2.3`,",
        "`section 6.6` and `(dissertation 7.3.1)` cite sections (the reading is in",
        "`docs/hooks/dissertation.py`). A `-` marks a part no docstring cites yet.",
        "Private helpers are listed by their module.",
        "",
        "## Equations",
        "",
        "| equation | in | what | implemented by |",
        "|---|---|---|---|",
    ]
    for number, (section, what) in sorted(EQUATIONS.items(), key=lambda kv: _key(kv[0])):
        lines.append(f"| ({number}) | {section} | {what} | "
                     f"{_cell(cites.get(Citation('equation', number), []))} |")
    lines += ["", "## Sections", "", "| section | title | cited by |", "|---|---|---|"]
    for number, title in sorted(SECTIONS.items(), key=lambda kv: _key(kv[0])):
        level = len(_key(number))
        shown = f"**{number}**" if level == 1 else number
        lines.append(f"| {shown} | {title} | "
                     f"{_cell(cites.get(Citation('section', number), []))} |")
    return "\n".join(lines) + "\n"
