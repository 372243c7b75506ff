"""jvtrack.Tracker: init/update gives jvtrack.track's boxes for every method, compiles once per
frame shape, takes BGR frames on request, and answers misuse with one clear error."""

import numpy as np
import pytest

import jvtrack
from jvtrack import synthetic
from jvtrack.trackers import METHODS, driver


@pytest.fixture(scope="module")
def small():
    """Two short synthetic sequences of one small shape (as tests/trackers/test_vote.py's, whose
    compiled functions are reused)."""
    return [synthetic.make_sequence(num_frames=12, height=96, width=128, seed=s) for s in (0, 1)]


def _online(tracker, frames, box):
    tracker.init(frames[0], box)
    rows = [tracker.box]
    for frame in frames[1:]:
        ok, box_t = tracker.update(frame)
        assert ok == (not tracker.lost)
        rows.append(box_t)
    return np.stack(rows)


@pytest.mark.parametrize("method", METHODS)
def test_updates_give_the_boxes_of_track(method, small):
    tracker = jvtrack.Tracker(method=method)
    for seq in small:
        expected = jvtrack.track_outputs(seq.frames, seq.boxes[0], method=method)
        got = _online(tracker, seq.frames, seq.boxes[0])
        np.testing.assert_array_equal(got, expected.box)
        assert tracker.score == pytest.approx(float(expected.score[-1]))
        assert tracker.lost == bool(expected.lost[-1])
        assert tracker.frames == len(seq.frames)


def test_no_compile_per_call_nor_per_tracker(small):
    first = jvtrack.Tracker(method="color")
    _online(first, small[0].frames, small[0].boxes[0])
    compiled = driver.track_chunk._cache_size()
    second = jvtrack.Tracker(method="color")  # another object, same settings and frame shape
    _online(second, small[1].frames, small[1].boxes[0])
    assert driver.track_chunk._cache_size() == compiled


def test_bgr_frames_are_converted(small):
    seq = small[0]
    rgb = _online(jvtrack.Tracker(method="color"), seq.frames, seq.boxes[0])
    bgr = _online(jvtrack.Tracker(method="color", bgr=True), seq.frames[..., ::-1],
                  seq.boxes[0])
    np.testing.assert_array_equal(bgr, rgb)


def test_misuse_is_one_clear_error(small):
    frames, box = small[0].frames, small[0].boxes[0]
    tracker = jvtrack.Tracker(method="color")
    with pytest.raises(RuntimeError, match="before Tracker.init"):
        tracker.update(frames[1])
    with pytest.raises(RuntimeError, match="call init"):
        _ = tracker.score
    with pytest.raises(ValueError, match="box"):
        tracker.init(frames[0], [500.0, 10.0, 20.0, 20.0])  # off the 128 x 96 frame
    with pytest.raises(ValueError, match=r"\(H, W, 3\) uint8 RGB"):
        tracker.init(frames[0].astype(np.float32), box)
    tracker.init(frames[0], box)
    with pytest.raises(ValueError, match="init's was 128x96"):
        tracker.update(np.zeros((100, 128, 3), np.uint8))
