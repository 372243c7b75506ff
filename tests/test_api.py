"""The public API's style, over every module of the installed package (as dm_pix's api_test):
every public function's parameters that have defaults are keyword-only."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import types

import pytest

# jvtrack's subpackages that live in their own top-level folder (pyproject's package-dir): an
# editable install finds them by a mapping, not in jvtrack/'s folder, so each is walked as well
ROOTS = ("jvtrack", "jvtrack.kernels", "jvtrack.calibration", "jvtrack.networks")


def _modules() -> list[types.ModuleType]:
    """Every module of the package: the roots and everything below them."""
    names = set()
    for root in ROOTS:
        package = importlib.import_module(root)
        names.add(root)
        names.update(
            m.name
            for m in pkgutil.walk_packages(package.__path__, prefix=root + ".")
            if not m.name.endswith(".__main__")
        )  # runs the command line on import
    return [importlib.import_module(n) for n in sorted(names)]


def _public_functions(module: types.ModuleType):
    """(qualified name, function) of the public functions defined in ``module`` (jitted ones
    included: their signature is the wrapped function's)."""
    for name, obj in vars(module).items():
        if name.startswith("_") or not callable(obj) or inspect.isclass(obj):
            continue
        inner = inspect.unwrap(obj)
        if not inspect.isfunction(inner) or inner.__module__ != module.__name__:
            continue  # imported from elsewhere (checked where it is defined) or not a function
        yield f"{module.__name__}.{name}", obj


def positional_defaults(fn) -> list[str]:
    """Names of ``fn``'s parameters that have a default but may be passed by position."""
    sig = inspect.signature(fn)
    return [
        p.name
        for p in sig.parameters.values()
        if p.default is not inspect.Parameter.empty
        and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
    ]


def test_walk_finds_every_subpackage():
    names = {m.__name__ for m in _modules()}
    for expected in (
        "jvtrack.api",
        "jvtrack.kernels.boxes",
        "jvtrack.kernels.crops",
        "jvtrack.trackers.color",
        "jvtrack.trackers.vote",
        "jvtrack.trackers.driver",
        "jvtrack.calibration.mono",
        "jvtrack.networks.efficientnet",
        "jvtrack.sweeps",
    ):
        assert expected in names


def test_checker_flags_a_positional_default():
    def bad(frames, box, method="color", *, config=None):
        del frames, box, method, config

    def good(frames, box, *, method="color"):
        del frames, box, method

    assert positional_defaults(bad) == ["method"]
    assert positional_defaults(good) == []


@pytest.mark.parametrize("module", _modules(), ids=lambda m: m.__name__)
def test_defaults_are_keyword_only(module):
    bad = {
        name: args for name, fn in _public_functions(module) if (args := positional_defaults(fn))
    }
    assert not bad, f"parameters with defaults must be keyword-only: {bad}"
