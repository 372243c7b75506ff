"""Tracking a stream pair by pair (jvtrack.stereo.track): the same poses as the sequence run,
online smoothing equal to the batch smoother, and each pair handed on as soon as it is tracked."""
import numpy as np
import pytest

from jvtrack.stereo import reasons, smoothing, track


def test_stream_equals_the_sequence_run(tracked, geom):
    _, pose, lefts, rights = tracked
    handed = []
    pairs = track.run(zip(lefts[:6], rights[:6]), geom, on_pair=handed.append, fps=30.0)
    assert handed == pairs and [p.frame for p in pairs] == list(range(6))
    assert [p.t for p in pairs] == pytest.approx([i / 30.0 for i in range(6)])
    np.testing.assert_array_equal(np.stack([p.leds for p in pairs]), pose.leds[:6])
    np.testing.assert_array_equal(np.stack([p.tip for p in pairs]), pose.tip[:6])
    np.testing.assert_array_equal(np.stack([p.direction for p in pairs]), pose.direction[:6])
    assert all(p.smoothed is None for p in pairs)


def test_online_mean_is_the_batch_mean_and_failures_are_reported(tracked, geom):
    _, _, lefts, rights = tracked
    pairs = track.run(zip(lefts[8:14], rights[8:14]), geom, smooth="mean", fps=30.0)
    # pairs 10-12 of the fixture hide the red LED in the left camera
    assert [p.ok for p in pairs] == [True, True, False, False, False, True]
    assert [p.reason for p in pairs] == [reasons.OK] * 2 + [reasons.MISSING] * 3 + [reasons.OK]
    tips = np.nan_to_num(np.stack([p.tip for p in pairs])).astype(np.float32)
    ok = np.array([p.ok for p in pairs])
    batch = np.asarray(smoothing.moving_mean(tips, ok))
    np.testing.assert_allclose(np.stack([p.smoothed for p in pairs]), batch, atol=1e-5)


def test_unknown_smoother_is_refused(geom):
    with pytest.raises(ValueError, match="smoothing must be one of"):
        track.StreamTracker(geom, smooth="median")
