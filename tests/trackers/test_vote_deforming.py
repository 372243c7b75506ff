"""The vote tracker's sharpness weights of the votes and the filter for deforming targets
(``sharpness_weighting``; issue 30 item 4, decision record 49), by hand and against the reversed
rule.

Hand-made frames: a target of a rigid top half (30 x 20 px: red, yellow and purple thirds) and
a blue "limb" (14 x 20 px) that swings along the bottom half (+-11 px, 8 frames a period, out of
the box by up to 4 px), the whole target drifting 1 px a frame right on green.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import hough
from jvtrack.trackers import vote
from jvtrack.trackers.vote import sharpness

HW = jnp.array([120, 120], jnp.int32)
RED, GREEN, BLUE, YELLOW, PURPLE = ([220, 30, 30], [0, 160, 0], [30, 30, 220], [230, 230, 20],
                                    [200, 30, 200])
RIGID = (RED, YELLOW, PURPLE)
BOX = np.array([45.0, 40.0, 30.0, 40.0], np.float32)
INIT = jax.jit(vote.init, static_argnames="config")
STEP = jax.jit(vote.step, static_argnames="config")


def _limb_x(t):
    return 11 + int(round(11 * np.sin(2 * np.pi * t / 8)))


def _frame(t):
    """Frame t: the rigid top at x 45+t .. 74+t, y 40 .. 59; the limb at y 60 .. 79."""
    f = np.zeros((120, 120, 3), np.uint8)
    f[...] = GREEN
    x0 = 45 + t
    for i, color in enumerate(RIGID):
        f[40:60, x0 + 10 * i:x0 + 10 * i + 10] = color
    f[60:80, x0 + _limb_x(t) - 2:x0 + _limb_x(t) + 12] = BLUE
    return jnp.asarray(f)


def test_peak_to_sidelobe_by_hand():
    """PSR = (peak - mean) / std of the map outside +-exclude px around the peak (numpy), 0 on
    a flat map."""
    rng = np.random.default_rng(0)
    scores = rng.uniform(0.0, 1.0, (24, 24)).astype(np.float32)
    scores[10, 7] = 5.0
    peak = hough.peak(jnp.asarray(scores))
    got = float(jax.jit(sharpness.peak_to_sidelobe, static_argnums=2)(scores, peak, 2.1))
    yy, xx = np.mgrid[:24, :24]
    side = (np.abs(xx - 7) > 2.1) | (np.abs(yy - 10) > 2.1)
    want = (5.0 - scores[side].mean()) / scores[side].std()
    assert got == pytest.approx(want, rel=1e-5)
    flat = jnp.ones((24, 24))
    assert float(sharpness.peak_to_sidelobe(flat, hough.peak(flat), 2.1)) == 0.0


def test_sharpness_weights():
    """Each map's PSR over its usual PSR: equally sharp gives today's weights (factors 1, 1); a
    flat filter gives the votes the say (factors 2 and ~0), a flat vote map the filter (the
    reversed rule, weights swapped, fails both); untrusted votes leave the filter at 1; the
    usual PSR is the frame's own before any is held."""
    ref = jnp.array([10.0, 40.0])
    for sharp, want in (((5.0, 20.0), (1.0, 1.0)), ((10.0, 0.0), (2.0, 0.0)),
                        ((0.0, 40.0), (0.0, 2.0)), ((30.0, 40.0), (1.5, 0.5))):
        w_votes, w_filter = sharpness.weights(jnp.asarray(sharp), ref, jnp.bool_(True))
        assert (float(w_votes), float(w_filter)) == pytest.approx(want, abs=5e-3), sharp
    _, w_filter = sharpness.weights(jnp.array([10.0, 0.0]), ref, jnp.bool_(False))
    assert float(w_filter) == 1.0
    np.testing.assert_array_equal(
        np.asarray(sharpness.reference(jnp.array([0.0, 0.0]), jnp.array([3.0, 4.0]))), [3, 4])
    np.testing.assert_array_equal(np.asarray(sharpness.reference(ref, jnp.array([3.0, 4.0]))),
                                  np.asarray(ref))


def test_sharpness_reference_in_the_step():
    """With sharpness weighting the state holds no usual PSR after init; the first step takes
    its own maps' PSRs, later steps blend at filter_rate, and the box follows the target."""
    config = dataclasses.replace(vote.DEFAULT, sharpness_weighting=True)
    params = vote.default_params()
    state = INIT(_frame(0), BOX, HW, config=config, params=params)
    np.testing.assert_array_equal(np.asarray(state.sharpness_ref), [0.0, 0.0])
    first, out = STEP(state, _frame(1), HW, config=config, params=params)
    assert np.all(np.asarray(first.sharpness_ref) > 0)
    second, out = STEP(first, _frame(2), HW, config=config, params=params)
    moved = np.abs(np.asarray(second.sharpness_ref) - np.asarray(first.sharpness_ref))
    assert np.all(moved > 0) and np.all(moved < 0.05 * np.asarray(first.sharpness_ref))
    assert abs(float(out.box[0]) - 47.0) < 2.0
    with pytest.raises(ValueError, match="appearance"):
        dataclasses.replace(vote.DEFAULT, appearance=False, sharpness_weighting=True)
