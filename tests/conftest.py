"""Shared test fixtures."""
import atexit
import os
import shutil
import tempfile
from pathlib import Path

import cv2
import jax
import pytest
from jax.experimental.compilation_cache import compilation_cache

from jvtrack import sequences
from jvtrack import shared_data as data_rule

# `jvtrack ba` and `jvtrack calibrate` switch on jax's persistent compilation cache; a test that
# runs them must neither write into the user's ~/.cache nor leave the cache on for later tests.
os.environ["JVTRACK_CACHE_DIR"] = tempfile.mkdtemp(prefix="jvtrack-test-cache-")
atexit.register(shutil.rmtree, os.environ["JVTRACK_CACHE_DIR"], True)


# The files that take minutes (the notebooks, whole trackers compiled many ways, a local Ray,
# the docs' examples, the training runs), longest first by a profile of the suite: pytest-xdist
# hands whole files to its two workers in collection order, so these start first and the run
# does not end with one worker in a long file while the other has nothing left.
LONGEST_FIRST = (
    "notebooks/test_notebooks.py", "trackers/test_concept.py", "test_distributed.py",
    "test_docs.py", "training/test_loop.py", "test_online.py", "training/test_siamese.py",
    "trackers/test_vote.py", "trackers/test_color.py", "calibration/test_stereo_single_jit.py",
)


def pytest_collection_modifyitems(items):
    """Collect LONGEST_FIRST's files first, in its order; the order within each file, and of
    the other files, stays as collected."""
    tests = Path(__file__).parent

    def rank(item):
        name = item.path.relative_to(tests).as_posix()
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)

    items.sort(key=rank)


@pytest.fixture(autouse=True)
def no_persistent_cache_after_test():
    """Switch jax's persistent compilation cache back off after a test that switched it on."""
    yield
    if jax.config.jax_compilation_cache_dir is not None:
        jax.config.update("jax_compilation_cache_dir", None)
        compilation_cache.reset_cache()


@pytest.fixture
def float64():
    """Run a test with jax's float64 on: calibration and geometry are tested in float64. The
    global default stays float32 for the trackers tested in the same process."""
    with jax.enable_x64(True):
        yield


@pytest.fixture(scope="session")
def shared_data():
    """``shared_data("tracking", "Crossing")``: the Path of that part of the development data,
    found by :mod:`jvtrack.shared_data`'s rule ($JVTRACK_DATA, else ``shared/data`` in the first
    folder upwards); the test skips, with the rule's message naming what is missing, when the
    data or the part is absent. Session-scoped, so fixtures of any scope may use it."""

    def locate(*parts: str) -> Path:
        try:
            return data_rule.path(*parts)
        except FileNotFoundError as missing:
            wanted = " ".join(["needs the shared data", "/".join(parts)]).strip()
            pytest.skip(f"{wanted}: {missing}")

    return locate


@pytest.fixture(scope="session")
def write_otb():
    """``write_otb(root, name, frames, boxes, ext="jpg")``: a sequence as an OTB folder,
    ``root/name/img/0001.<ext>`` ... (frames (T, H, W, 3) uint8 RGB, written by cv2) and a
    1-based ``groundtruth_rect.txt`` of boxes (T, 4) 0-based; returns the folder. Session-scoped,
    so fixtures of any scope may use it."""

    def write(root, name, frames, boxes, *, ext="jpg"):
        folder = Path(root) / name
        (folder / "img").mkdir(parents=True)
        for i, frame in enumerate(frames):
            cv2.imwrite(str(folder / "img" / f"{i + 1:04d}.{ext}"),
                        cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        sequences.write_boxes(folder / "groundtruth_rect.txt", boxes)
        return folder

    return write
