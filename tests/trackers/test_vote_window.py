"""The vote tracker's two readings of its search window (5.3.1's "2.8 times the box"): per axis
(the box stretched to B x B window px) and isotropic (a square window of 2.8 times the box's
geometric-mean side, one resampling scale, the box's aspect kept at B^2 window px of area), and
the votes of an R-table whose offsets follow the box's aspect."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack import evaluation
from jvtrack.kernels import hough
from jvtrack.trackers import driver, get_tracker, vote
from jvtrack.trackers.vote import model, voting, window

PER_AXIS = dataclasses.replace(vote.DEFAULT, isotropic=False)
ISOTROPIC = dataclasses.replace(vote.DEFAULT, isotropic=True)
THIN = jnp.array([100.0, 80.0, 12.0, 30.0])  # a 12 x 30 px pedestrian's box


@pytest.mark.parametrize("config", [PER_AXIS, ISOTROPIC], ids=["per-axis", "isotropic"])
def test_box_size_is_the_box_in_its_own_window(config):
    """The box's window-px size times the image px per window px is the box's image size, and
    its area is B^2 (the canonical area) in both readings."""
    wbox = window.image_box(THIN, config)
    size = window.box_size(THIN, config)
    np.testing.assert_allclose(np.asarray(size * wbox[2:] / config.window), np.asarray(THIN[2:]),
                               rtol=1e-5)
    np.testing.assert_allclose(float(size[0] * size[1]), config.box_px**2, rtol=1e-5)
    np.testing.assert_allclose(np.asarray(wbox[:2] + wbox[2:] / 2),
                               np.asarray(THIN[:2] + THIN[2:] / 2), rtol=1e-6)


def test_isotropic_window_is_square_and_keeps_the_aspect():
    """Isotropic: the window is 2.8 x sqrt(12 * 30) px on both axes and the box keeps its
    12 : 30 aspect; per axis: 2.8 x (12, 30) and the box is square in window px."""
    side = ISOTROPIC.window_ratio * np.sqrt(12.0 * 30.0)
    np.testing.assert_allclose(np.asarray(window.image_box(THIN, ISOTROPIC)[2:]), [side, side],
                               rtol=1e-5)
    size = np.asarray(window.box_size(THIN, ISOTROPIC))
    np.testing.assert_allclose(size[0] / size[1], 12.0 / 30.0, rtol=1e-5)
    np.testing.assert_allclose(np.asarray(window.image_box(THIN, PER_AXIS)[2:]),
                               [2.8 * 12.0, 2.8 * 30.0], rtol=1e-5)
    np.testing.assert_allclose(np.asarray(window.box_size(THIN, PER_AXIS)),
                               [PER_AXIS.box_px] * 2, rtol=1e-6)


def test_traced_offsets_vote_as_the_static_kernel():
    """voting.vote_map with traced offsets equals jvtrack.kernels.hough.vote_map with the same
    offsets as static ints, also where an offset reaches past the window's border."""
    rng = np.random.default_rng(0)
    size = window.box_size(THIN, ISOTROPIC)
    offsets = np.array(voting.offsets(size, ISOTROPIC))
    offsets[0] = (40, -47)  # past the border: those votes are 0
    weights = jnp.asarray(rng.random((96, 96, len(offsets))), jnp.float32)
    got = jax.jit(voting.vote_map, static_argnames="reach")(weights, jnp.asarray(offsets),
                                                            reach=48)
    want = hough.vote_map(weights, offsets=tuple(map(tuple, offsets.tolist())))
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-5, atol=1e-5)


def test_offsets_follow_the_box_aspect():
    """The R-table's (dx, dy) entries are the box fractions times the box's window-px size:
    for the thin box the y reach is 30 / 12 times the x reach."""
    size = window.box_size(THIN, ISOTROPIC)
    d = np.asarray(voting.offsets(size, ISOTROPIC))
    want = np.round(model.entry_fractions(ISOTROPIC) * np.asarray(size))
    np.testing.assert_array_equal(d, want)
    assert np.abs(d[:, 1]).max() > 2 * np.abs(d[:, 0]).max()


def walking_thin_target(num_frames: int = 40, *, seed: int = 0):
    """A 12 x 30 px target (red above blue, each unique) walking right 1.5 px a frame on a
    green clutter of darker rectangles; ``(frames (T, 160, 240, 3) uint8, boxes (T, 4))``."""
    rng = np.random.default_rng(seed)
    bg = np.zeros((160, 240, 3), np.float64)
    bg[...] = (40, 150, 40)
    for _ in range(40):
        x0, y0 = rng.integers(0, 240), rng.integers(0, 160)
        bg[y0:y0 + rng.integers(3, 15), x0:x0 + rng.integers(3, 15)] = (30, rng.uniform(80, 140),
                                                                         30)
    frames = np.empty((num_frames, 160, 240, 3), np.uint8)
    boxes = np.empty((num_frames, 4))
    for t in range(num_frames):
        img = bg.copy()
        x = int(round(60 + 1.5 * t))
        img[60:75, x:x + 12] = (220, 30, 30)
        img[75:90, x:x + 12] = (30, 30, 220)
        img += rng.normal(0.0, 3.0, img.shape)
        frames[t] = np.clip(img, 0, 255).astype(np.uint8)
        boxes[t] = (x, 60, 12, 30)
    return frames, boxes


@pytest.mark.parametrize("config", [PER_AXIS, ISOTROPIC], ids=["per-axis", "isotropic"])
def test_a_thin_walking_target_is_followed(config):
    """Both readings follow the thin target (OPE AUC above 0.8; measured 0.929 per axis, 0.869
    isotropic), and the isotropic box keeps the target's aspect within 20 % (measured 0.400 to
    0.420 against 0.4)."""
    frames, gt = walking_thin_target()
    tracker = get_tracker("vote")
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    out = driver.track_sequence(tracker, frames, jnp.asarray(gt[0], jnp.float32),
                                jnp.int32(len(frames)), hw, config=config,
                                params=tracker.default_params())
    pred = np.concatenate([gt[:1], np.asarray(out.box)])
    assert float(evaluation.sequence_metrics(pred, gt).auc) > 0.8
    if config.isotropic:
        aspect = pred[:, 2] / pred[:, 3]
        assert np.all(np.abs(aspect / 0.4 - 1) < 0.2), aspect
