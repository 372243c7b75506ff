"""The vendored three.js is the build that package.json and package-lock.json pin
(scripts/vendor_three.py writes it; its MANIFEST.json records what it wrote)."""
import hashlib
import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
VENDOR = ROOT / "jvtrack" / "server" / "static" / "vendor" / "three"


def _script():
    spec = importlib.util.spec_from_file_location("vendor_three",
                                                  ROOT / "scripts" / "vendor_three.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def manifest():
    return json.loads((VENDOR / "MANIFEST.json").read_text())


def test_the_lock_pins_three_with_its_integrity():
    pin = _script().locked(ROOT)
    package = json.loads((ROOT / "package.json").read_text())
    assert pin["version"] == package["dependencies"]["three"] == "0.187.0"
    assert re.fullmatch(r"sha512-[A-Za-z0-9+/]{86}==", pin["integrity"]), pin["integrity"]


def test_lock_checks_refuse_a_range_or_a_disagreeing_lock(tmp_path):
    script = _script()
    package = json.loads((ROOT / "package.json").read_text())
    lock = json.loads((ROOT / "package-lock.json").read_text())
    package["dependencies"]["three"] = "^0.187.0"
    (tmp_path / "package.json").write_text(json.dumps(package))
    (tmp_path / "package-lock.json").write_text(json.dumps(lock))
    with pytest.raises(ValueError, match="exact version"):
        script.locked(tmp_path)
    package["dependencies"]["three"] = "0.186.0"
    (tmp_path / "package.json").write_text(json.dumps(package))
    with pytest.raises(ValueError, match="package-lock.json has three '0.187.0'"):
        script.locked(tmp_path)


def test_vendored_files_are_the_ones_the_lock_pins(manifest):
    pin = _script().locked(ROOT)
    assert manifest["package"] == "three"
    assert manifest["version"] == pin["version"] and manifest["integrity"] == pin["integrity"]
    assert manifest["minifier"].startswith(f"terser {pin['minifier_version']} ")
    on_disk = {p.relative_to(VENDOR).as_posix() for p in VENDOR.rglob("*") if p.is_file()}
    assert on_disk == set(manifest["files"]) | {"MANIFEST.json"}
    for name, entry in manifest["files"].items():
        digest = hashlib.sha256((VENDOR / name).read_bytes()).hexdigest()
        assert digest == entry["sha256"], f"{name} is not the file the script wrote"


def test_the_build_is_minified_and_says_its_version(manifest):
    core = (VENDOR / "three.core.js").read_text()
    assert "@license" in core and "SPDX-License-Identifier: MIT" in core  # banner kept
    # three's REVISION is the minor version: 0.187.0 -> "187" (minified: `x as REVISION` and
    # the const x="187")
    local = re.search(r"([\w$]+) as REVISION\b", core).group(1)
    revision = re.search(rf"(?:^|[,;{{\s]){re.escape(local)}=\"(\d+)\"", core).group(1)
    assert revision == manifest["version"].split(".")[1]
    for name, entry in manifest["files"].items():
        if entry["minified"]:
            text = (VENDOR / name).read_text()
            assert text.count("\n") < 20 and len(text) > 100_000, name
    assert "MIT License" in (VENDOR / "LICENSE").read_text()


def test_the_page_imports_the_vendored_files():
    page = (ROOT / "jvtrack" / "server" / "static" / "index.html").read_text()
    imports = json.loads(re.search(r'<script type="importmap">(.*?)</script>', page,
                                   re.S).group(1))["imports"]
    static = ROOT / "jvtrack" / "server" / "static"
    assert (static / imports["three"]).resolve() == VENDOR / "three.module.js"
    viewer = (static / "viewer.js").read_text()
    for addon in re.findall(r"from 'three/addons/([\w/]+\.js)'", viewer):
        assert (static / imports["three/addons/"] / addon).is_file(), addon
