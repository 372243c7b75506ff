"""Stereo inputs (jvtrack.stereo.sources): two cameras grabbed together with the dropped-frame
policy, two recordings decoded in background threads. Small frames, no tracking."""
import threading
import time

import cv2
import numpy as np
import pytest

from jvtrack.stereo import sources


def _frames(n, value0, shape=(24, 32, 3)):
    """BGR frames whose every pixel holds value0 + their number (which grab they came from)."""
    return [np.full(shape, value0 + k, np.uint8) for k in range(n)]


def _grab_of(pair):
    """(left, right) grab numbers encoded in a pair's RGB frames."""
    return int(pair.left[0, 0, 0]), int(pair.right[0, 0, 0]) - 100


def test_cameras_grab_both_then_retrieve_both_and_drop_pairs_whole(fake_camera):
    log = []
    left = fake_camera(_frames(8, 0), fail_grab={1}, log=log, name="L")
    right = fake_camera(_frames(8, 100), fail_retrieve={3, 5}, log=log, name="R")
    before = time.time()
    src = sources.StereoSource.from_captures(left, right, prefetch=2)
    pairs = list(src)
    after = time.time()
    src.close()
    # a pair one camera failed is dropped whole: never a frame paired with another grab's
    assert [p.index for p in pairs] == [0, 2, 4, 6, 7]
    assert all(_grab_of(p) == (p.index, p.index) for p in pairs)
    assert all(p.left.ctypes.data % 64 == 0 for p in pairs)
    n = sources.MAX_DROPS_IN_A_ROW  # the pairs after the cameras ran out: both failed
    assert src.dropped == {"left": 1 + n, "right": 2 + n} and src.dropped_pairs == 3 + n
    assert src.length is None
    # per pair: both grabs first, then both retrieves (none after a failed grab)
    assert log[:4] == [("grab", "L", 0), ("grab", "R", 0), ("retrieve", "L", 0),
                       ("retrieve", "R", 0)]
    assert log[4:6] == [("grab", "L", 1), ("grab", "R", 1)]
    assert log[6][0] == "grab"
    stamps = [p.capture_time for p in pairs]
    assert before <= stamps[0] and stamps == sorted(stamps) and stamps[-1] <= after
    # the cameras ran out: both fail, MAX_DROPS_IN_A_ROW times, and the stream ended
    assert src.ended == (f"the left and right camera delivered no frame for "
                         f"{sources.MAX_DROPS_IN_A_ROW} pairs in a row")
    assert left.released and right.released


def test_capture_time_is_when_both_grabs_returned(fake_camera):
    """A grab blocks until its camera's frame is in: the pair's time is after both."""
    left = fake_camera(_frames(3, 0), grab_s=0.02)
    right = fake_camera(_frames(3, 100), grab_s=0.03)
    src = sources.StereoSource.from_captures(left, right)
    pairs = list(src)
    assert len(pairs) == 3
    for k, pair in enumerate(pairs):
        assert max(left.returned[k], right.returned[k]) <= pair.capture_time
        assert pair.capture_time - right.returned[k] < 0.02


def test_a_camera_that_stops_ends_the_stream(fake_camera):
    left = fake_camera(_frames(100, 0))
    right = fake_camera(_frames(100, 100), fail_grab=set(range(3, 100)))
    src = sources.StereoSource.from_captures(left, right)
    assert [p.index for p in src] == [0, 1, 2]
    assert src.ended == (f"the right camera delivered no frame for "
                         f"{sources.MAX_DROPS_IN_A_ROW} pairs in a row")
    assert src.dropped == {"left": 0, "right": sources.MAX_DROPS_IN_A_ROW}
    assert src.dropped_pairs == sources.MAX_DROPS_IN_A_ROW
    never = fake_camera(_frames(5, 100), fail_grab=set(range(100)))
    with pytest.raises(ValueError, match="the cameras delivered no pair: the right camera"):
        sources.StereoSource.from_captures(fake_camera(_frames(50, 0)), never)
    assert never.released


def test_cameras_of_different_sizes(fake_camera):
    small = fake_camera(_frames(3, 100, shape=(12, 16, 3)))
    with pytest.raises(ValueError, match="left frames are 32x24 but right frames are 16x12"):
        sources.StereoSource.from_captures(fake_camera(_frames(3, 0)), small)
    with pytest.raises(ValueError, match="frames are 32x24 but the calibration is for 64x48"):
        sources.StereoSource.from_captures(fake_camera(_frames(3, 0)),
                                           fake_camera(_frames(3, 100)), image_size=(64, 48))
    assert small.released


def _write_video(path, frames):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, (64, 48))
    for f in frames:
        writer.write(f)
    writer.release()
    return path


def _read_sequentially(path):
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        out.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    cap.release()
    return out


def test_videos_decode_in_one_thread_per_camera(tmp_path):
    rng = np.random.default_rng(0)
    paths = [_write_video(tmp_path / f"{side}.avi",
                          [rng.integers(0, 255, (48, 64, 3), np.uint8) for _ in range(12)])
             for side in sources.SIDES]
    threads = threading.active_count()
    src = sources.StereoSource(*map(str, paths), prefetch=3)
    assert src.length == 12 and src.size == (64, 48)
    it = iter(src)
    first = next(it)
    assert threading.active_count() == threads + 2  # a decoding thread per camera
    pairs = [first, *it]
    src.close()
    assert threading.active_count() == threads
    expected = [_read_sequentially(p) for p in paths]
    assert [p.index for p in pairs] == list(range(12))
    for k, pair in enumerate(pairs):
        np.testing.assert_array_equal(pair.left, expected[0][k])
        np.testing.assert_array_equal(pair.right, expected[1][k])
        assert np.isnan(pair.capture_time)
        # aligned, so that jax.device_put uses them in place
        assert pair.left.ctypes.data % 64 == 0 and pair.right.ctypes.data % 64 == 0
    assert src.ended is None and src.dropped_pairs == 0
    # closed early: the threads stop too
    src = sources.StereoSource(*map(str, paths), prefetch=2)
    next(iter(src))
    src.close()
    assert threading.active_count() == threads


def test_recordings_of_uncounted_lengths_stop_with_the_shorter(monkeypatch, tmp_path):
    """A container that does not count its frames: the pairs stop with the side that ends."""
    frames = {"left": _frames(5, 0), "right": _frames(3, 100)}
    monkeypatch.setattr(sources, "_file_frames",
                        lambda spec, side, prefetch: (iter(frames[side]), None))
    src = sources.StereoSource(str(tmp_path / "l.avi"), str(tmp_path / "r.avi"))
    assert src.length is None
    assert [p.index for p in src] == [0, 1, 2]
    assert src.ended == "right ended after 3 frames, the other side has more: 3 pairs"
