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

# One persistent compilation cache for the whole run, in a temporary folder: most of the suite's
# time is XLA compiling, and the run's processes (the two pytest-xdist workers, the notebooks'
# kernels, the command lines the tests start) compile many of the same programs; each is
# compiled once and loaded from the cache elsewhere (the same executable, so the same
# arithmetic). The folder is made by the first process (pytest's, before it starts its
# workers; xdist's workers have PYTEST_XDIST_WORKER set) and inherited by every process the run
# starts, through JAX_COMPILATION_CACHE_DIR; JVTRACK_CACHE_DIR points there too, so `jvtrack ba`
# and `jvtrack calibrate` never write into the user's ~/.cache. A size cap makes jax lock the
# folder around each read and write (a file being written is never read half-written).
if "PYTEST_XDIST_WORKER" not in os.environ:
    os.environ["JVTRACK_CACHE_DIR"] = tempfile.mkdtemp(prefix="jvtrack-test-cache-")
    atexit.register(shutil.rmtree, os.environ["JVTRACK_CACHE_DIR"], True)
SUITE_CACHE = {
    "jax_compilation_cache_dir": os.environ["JVTRACK_CACHE_DIR"],
    # jax's default: a program that compiles faster is compiled again in each process
    "jax_persistent_cache_min_compile_time_secs": 1.0,
    "jax_persistent_cache_min_entry_size_bytes": 0,
    "jax_compilation_cache_max_size": 8 * 2**30,
}
for _name, _value in SUITE_CACHE.items():
    os.environ[_name.upper()] = str(_value)  # for the processes the tests start
    jax.config.update(_name, _value)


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
def suite_compilation_cache():
    """Put the run's persistent compilation cache back after a test that changed it (the command
    lines' ``enable_compilation_cache`` sets its own thresholds)."""
    yield
    changed = {k: v for k, v in SUITE_CACHE.items() if getattr(jax.config, k) != v}
    for name, value in changed.items():
        jax.config.update(name, value)
    if "jax_compilation_cache_dir" in changed:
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
