"""Package discovery for jvtrack's source folders (metadata lives in pyproject.toml).

Three top-level folders install under the ``jvtrack`` namespace (``kernels/`` as
``jvtrack.kernels`` and so on) so nothing generic lands in site-packages. ``SOURCE_ROOTS`` maps
each import name to its folder, and every package below a root (a folder with ``__init__.py``)
is found here, so a new subpackage is never missing from the built wheel
(``tests/test_packaging.py`` builds the wheel and checks every module is in it).
"""
from setuptools import find_packages, setup

SOURCE_ROOTS = {
    "jvtrack": "jvtrack",
    "jvtrack.kernels": "kernels",
    "jvtrack.networks": "networks",
    "jvtrack.calibration": "calibration",
}


def _packages_and_dirs():
    packages, dirs = [], {}
    for name, folder in SOURCE_ROOTS.items():
        dirs[name] = folder
        packages.append(name)
        for sub in find_packages(folder):
            packages.append(f"{name}.{sub}")
    return packages, dirs


packages, package_dir = _packages_and_dirs()
setup(packages=packages, package_dir=package_dir)
