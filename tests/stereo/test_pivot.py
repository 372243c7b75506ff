"""Pivot calibration: the tip in the holder frame, and its file."""
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.stereo import pivot, simulate


def test_pivot_recovers_the_tip_in_the_holder_frame(scene):
    rot, tips = simulate.pivot_path(n=40)
    holder = scene.holder
    off = np.array([1.5, -2.0, 0.0])  # a tip off the LED normal: not (7.7)'s (0, 0, D)
    leds = simulate.pose_leds(holder, rot, tips) + (rot @ off)[:, None, :]
    leds = leds + np.random.default_rng(3).normal(0, 0.02, leds.shape)
    cal = pivot.calibrate(jnp.asarray(leds, jnp.float32), jnp.ones(40, bool))
    # tip = center + R p with the holder frame of tip.holder_frame (x towards red)
    assert abs(float(cal.tip_holder[2]) - holder.tip_offset) < 0.1
    np.testing.assert_allclose(np.asarray(cal.pivot), tips[0], atol=0.1)
    assert float(cal.rms) < 0.1


def test_pivot_file(tmp_path):
    cal = pivot.PivotCalibration(jnp.array([0.1, 0.2, 90.0]), jnp.zeros(3), jnp.float32(0.1),
                                 jnp.int32(10))
    pivot.save(tmp_path / "p.json", cal)
    np.testing.assert_allclose(pivot.load(tmp_path / "p.json"), [0.1, 0.2, 90.0], rtol=1e-6)
    (tmp_path / "q.json").write_text('{"rms": 1}')
    with pytest.raises(ValueError, match="not a pivot"):
        pivot.load(tmp_path / "q.json")
