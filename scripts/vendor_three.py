"""Vendor three.js for the viewer: the pinned npm tarball, checked, minified, under static/vendor/.

    python scripts/vendor_three.py          # (re)write jvtrack/server/static/vendor/three/
    python scripts/vendor_three.py --check  # rebuild in a temporary folder and compare

What it does, from the repository root's ``package.json`` and ``package-lock.json``:

1. ``npm ci`` of the lock in a temporary folder (the minifier, ``terser``, at its locked version;
   npm checks every tarball it installs against the lock's integrity);
2. ``npm pack three@VERSION``: the tarball itself, whose SHA-512 must equal the lock's
   ``integrity`` field for ``node_modules/three`` (otherwise it stops and writes nothing);
3. out of that tarball: ``build/three.core.js`` and ``build/three.module.js`` minified with terser
   (three 0.187.0 ships no minified build; the file names are kept, so three.module.js still
   imports ./three.core.js unchanged), the addons the viewer imports as shipped
   (``examples/jsm/controls/OrbitControls.js``, ``examples/jsm/webxr/ARButton.js``; the package
   has no minified addons) and ``LICENSE``;
4. ``MANIFEST.json`` beside them: the package, version and integrity, the minifier, and per
   written file its source in the tarball and its SHA-256 (tests/server/test_vendor.py reads it).

The page maps the bare name ``three`` and ``three/addons/`` to these files with an import map
(static/index.html). Needs node and npm with access to the registry.
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import json
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = ROOT / "jvtrack" / "server" / "static" / "vendor" / "three"
PACKAGE = "three"
MINIFIER = "terser"
# written file (relative to TARGET) -> (member of the tarball, minified)
FILES = {
    "three.core.js": ("package/build/three.core.js", True),
    "three.module.js": ("package/build/three.module.js", True),
    "addons/controls/OrbitControls.js": ("package/examples/jsm/controls/OrbitControls.js", False),
    "addons/webxr/ARButton.js": ("package/examples/jsm/webxr/ARButton.js", False),
    "LICENSE": ("package/LICENSE", False),
}
# ES module input (strict, top-level names local), compress and mangle; keep @license comments
TERSER_ARGS = ("--module", "--compress", "--mangle", "--comments", "some")


def locked(root: Path = ROOT) -> dict:
    """The pin of ``PACKAGE`` and the minifier: {"version", "integrity", "minifier_version"}.

    Raises ValueError when package.json does not pin an exact version or the lock disagrees.
    """
    manifest = json.loads((root / "package.json").read_text())
    lock = json.loads((root / "package-lock.json").read_text())
    out = {}
    for name, section, key in ((PACKAGE, "dependencies", "version"),
                               (MINIFIER, "devDependencies", "minifier_version")):
        pin = manifest.get(section, {}).get(name)
        entry = lock.get("packages", {}).get(f"node_modules/{name}", {})
        if not pin or not pin[0].isdigit():
            raise ValueError(f"package.json: {section}.{name} must pin an exact version, "
                             f"got {pin!r}")
        if entry.get("version") != pin:
            raise ValueError(f"package-lock.json has {name} {entry.get('version')!r}, "
                             f"package.json pins {pin!r}: run npm install --package-lock-only")
        out[key] = pin
        if name == PACKAGE:
            out["integrity"] = entry.get("integrity", "")
    if not out["integrity"].startswith("sha512-"):
        raise ValueError(f"package-lock.json: {PACKAGE} has no sha512 integrity field")
    return out


def sri_sha512(path: Path) -> str:
    """The Subresource Integrity string (``sha512-<base64>``) of a file, as npm's lock writes."""
    digest = hashlib.sha512(path.read_bytes()).digest()
    return "sha512-" + base64.b64encode(digest).decode()


def _npm(args, cwd):
    done = subprocess.run(["npm", *args], cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"npm {' '.join(args)} failed:\n{done.stderr[-2000:]}")
    return done.stdout


def build(out: Path, work: Path) -> None:
    """Write the vendored files and MANIFEST.json into ``out`` (a new or empty folder)."""
    pin = locked()
    for name in ("package.json", "package-lock.json"):
        shutil.copy(ROOT / name, work / name)
    _npm(["ci", "--ignore-scripts", "--no-audit", "--no-fund"], work)
    packed = json.loads(_npm(["pack", f"{PACKAGE}@{pin['version']}", "--json",
                              "--pack-destination", str(work)], work))
    tarball = work / packed[0]["filename"]
    got = sri_sha512(tarball)
    if got != pin["integrity"]:
        raise ValueError(f"{tarball.name}: integrity {got} is not the lock's {pin['integrity']}")
    terser = work / "node_modules" / ".bin" / MINIFIER
    files = {}
    with tarfile.open(tarball, "r:gz") as tar:
        for dest, (member, minify) in FILES.items():
            target = out / dest
            target.parent.mkdir(parents=True, exist_ok=True)
            data = tar.extractfile(member).read()
            if minify:
                source = work / "src" / dest
                source.parent.mkdir(parents=True, exist_ok=True)
                source.write_bytes(data)
                subprocess.run([str(terser), str(source), *TERSER_ARGS, "--output", str(target)],
                               check=True)
            else:
                target.write_bytes(data)
            files[dest] = {"source": member.removeprefix("package/"), "minified": minify,
                           "sha256": hashlib.sha256(target.read_bytes()).hexdigest()}
    record = {"package": PACKAGE, "version": pin["version"], "integrity": pin["integrity"],
              "minifier": f"{MINIFIER} {pin['minifier_version']} {' '.join(TERSER_ARGS)}",
              "files": files}
    (out / "MANIFEST.json").write_text(json.dumps(record, indent=2) + "\n")


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="rebuild in a temporary folder and compare with the vendored files")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fresh = tmp / "three"
        (tmp / "work").mkdir()
        build(fresh, tmp / "work")
        if args.check:
            want, have = _tree(fresh), _tree(TARGET) if TARGET.is_dir() else {}
            differ = sorted(n for n in want.keys() | have.keys() if want.get(n) != have.get(n))
            if differ:
                print(f"{TARGET} differs from the locked tarball: {', '.join(differ)}",
                      file=sys.stderr)
                return 1
            print(f"{TARGET} is what the lock gives")
            return 0
        if TARGET.exists():
            shutil.rmtree(TARGET)
        shutil.copytree(fresh, TARGET)
    for name, data in _tree(TARGET).items():
        print(f"{len(data):>9} {TARGET.relative_to(ROOT) / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
