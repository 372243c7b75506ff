"""The built wheel holds every module and data file of the source folders.

An editable install imports any new subpackage, so a package missing from the wheel would go
unnoticed; this builds the wheel from a copy of the source tree (as `pip install .` would) and
compares its contents with the tree.
"""
import ast
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _setup_roots() -> dict[str, str]:
    """setup.py's SOURCE_ROOTS (import name -> folder), read without running setup()."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "SOURCE_ROOTS":
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py defines no SOURCE_ROOTS")


def _expected_files() -> set[str]:
    """Wheel paths of every .py file below a package of each source root, and of data files."""
    expected = set()
    for name, folder in _setup_roots().items():
        base = ROOT / folder
        for path in base.rglob("*"):
            rel = path.relative_to(base)
            if "__pycache__" in rel.parts or not path.is_file():
                continue
            in_package = (path.parent / "__init__.py").exists()
            is_data = "static" in rel.parts or rel.parts[0] in ("data", "weights")
            if (path.suffix == ".py" and in_package) or (is_data and path.suffix != ".py"):
                expected.add("/".join([*name.split("."), *rel.parts]))
    return expected


@pytest.fixture(scope="module")
def wheel_names(tmp_path_factory) -> set[str]:
    src = tmp_path_factory.mktemp("src")
    ignore = shutil.ignore_patterns(".git", ".venv", ".ci-venv", "__pycache__", "*.egg-info",
                                    "build", "dist", "tests", "notebooks", "benchmarks")
    shutil.copytree(ROOT, src / "jvtrack-src", ignore=ignore)
    out = tmp_path_factory.mktemp("wheel")
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
           "-w", str(out), str(src / "jvtrack-src")]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    (wheel,) = out.glob("jvtrack-*.whl")
    with zipfile.ZipFile(wheel) as z:
        return set(z.namelist())


def test_wheel_holds_every_module_and_data_file(wheel_names):
    expected = _expected_files()
    assert "jvtrack/kernels/crops.py" in expected  # the mapping itself is read right
    missing = sorted(expected - wheel_names)
    assert not missing, f"missing from the wheel: {missing}"


def test_wheel_has_no_stray_top_level_packages(wheel_names):
    tops = {n.split("/")[0] for n in wheel_names if not n.startswith("jvtrack-")}
    assert tops == {"jvtrack"}, tops
