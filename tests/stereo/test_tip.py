"""Equations 7.4-7.7 by hand, and the holder frame."""
import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.stereo import tip

LEDS = np.array([[1.0, 2.0, 3.0], [4.0, 0.0, 3.0], [2.0, -1.0, 5.0]], np.float32)


def test_equations_by_hand():
    # (7.4) center = (7/3, 1/3, 11/3); (7.5) (Lr - Lg) x (Lr - Lb) = (-3, 2, 0) x (-1, 3, -2)
    #  = (2*-2 - 0*3, 0*-1 - (-3)*-2, -3*3 - 2*-1) = (-4, -6, -7); |T| = sqrt(101)
    np.testing.assert_allclose(tip.center(LEDS), [7 / 3, 1 / 3, 11 / 3], rtol=1e-6)
    np.testing.assert_allclose(tip.normal(LEDS), [-4.0, -6.0, -7.0], rtol=1e-6)
    d = np.array([-4.0, -6.0, -7.0]) / np.sqrt(101.0)
    np.testing.assert_allclose(tip.direction(LEDS), d, rtol=1e-6)
    np.testing.assert_allclose(tip.tip(LEDS, 10.0), np.array([7, 1, 11]) / 3 + 10 * d,
                               rtol=1e-6)


def test_holder_frame_and_generalized_tip():
    rot, c = tip.holder_frame(LEDS)
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-6)
    assert np.linalg.det(rot) > 0
    np.testing.assert_allclose(rot[:, 2], tip.direction(LEDS), atol=1e-6)
    # x points at the red LED (within the LED plane)
    assert float(jnp.dot(rot[:, 0], LEDS[0] - c)) > 0
    np.testing.assert_allclose(tip.tip_from_holder(LEDS, jnp.array([0.0, 0.0, 10.0])),
                               tip.tip(LEDS, 10.0), atol=1e-5)


def test_swapping_two_leds_flips_the_normal():
    swapped = LEDS[[0, 2, 1]]
    np.testing.assert_allclose(tip.direction(swapped), -tip.direction(LEDS), atol=1e-6)


def test_jit_equals_eager_and_broadcasts():
    batch = np.stack([LEDS, LEDS + 1.0])
    eager = tip.tip(batch, 5.0)
    np.testing.assert_allclose(jax.jit(tip.tip)(batch, 5.0), eager, atol=1e-6)
    np.testing.assert_allclose(eager[1] - eager[0], [1.0, 1.0, 1.0], atol=1e-5)
