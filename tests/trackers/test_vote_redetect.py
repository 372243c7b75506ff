"""The vote tracker's lost state and re-detection (``VoteConfig.redetect_after``): a target
that leaves and comes back elsewhere is reported lost while it is gone and found again by the
first frame's model only with re-detection on, and a lookalike of other colors is not taken
for it."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.trackers import driver, get_tracker, vote
from jvtrack.trackers.vote import redetect

TRACKER = get_tracker("vote")
REDETECT = dataclasses.replace(vote.DEFAULT, redetect_after=3)
NO_REDETECT = dataclasses.replace(vote.DEFAULT, redetect_after=None)
GONE, BACK = 10, 20  # the target is absent in frames GONE .. BACK - 1
JUMP = 40  # px it comes back to the right of where it left


def leaving_target(colors=((220, 30, 30), (30, 30, 220)), num_frames: int = 32):
    """A 20 x 20 px target (two colors, top and bottom half) on a green field with a little
    noise, still at x = 60 until it leaves at frame GONE; from BACK on it is at x = 60 + JUMP.
    Returns ``(frames (T, 120, 200, 3) uint8, boxes (T, 4) with NaN rows while absent)``."""
    rng = np.random.default_rng(0)
    frames = np.empty((num_frames, 120, 200, 3), np.uint8)
    boxes = np.full((num_frames, 4), np.nan)
    for t in range(num_frames):
        img = np.zeros((120, 200, 3)) + (40, 150, 40)
        if t < GONE or t >= BACK:
            x = 60 + (JUMP if t >= BACK else 0)
            img[50:60, x:x + 20] = colors[0]
            img[60:70, x:x + 20] = colors[1]
            boxes[t] = (x, 50, 20, 20)
        img += rng.normal(0.0, 3.0, img.shape)
        frames[t] = np.clip(img, 0, 255).astype(np.uint8)
    return frames, boxes


def _run(frames, box, config):
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    out = driver.track_sequence(TRACKER, frames, jnp.asarray(box, jnp.float32),
                                jnp.int32(len(frames)), hw, config=config,
                                params=TRACKER.default_params())
    return np.asarray(out.box), np.asarray(out.lost)  # frames 1..T-1


@pytest.fixture(scope="module")
def leaving():
    return leaving_target()


def test_lost_while_the_target_is_gone(leaving):
    """Lambda (5.10) of the empty field is below ``occlusion``: every absent frame is lost, no
    frame before it."""
    frames, gt = leaving
    _, lost = _run(frames, gt[0], NO_REDETECT)
    assert not lost[:GONE - 1].any()
    assert lost[GONE - 1:BACK - 1].all()


def test_found_again_only_with_redetection(leaving):
    """The target comes back 40 px away, beyond the step's window (2.8 x 20 px around the last
    box) but inside the 3 x wider one: with re-detection the box is on it within a few frames
    and not lost; without, it stays lost where the target left."""
    frames, gt = leaving
    boxes, lost = _run(frames, gt[0], REDETECT)
    assert not lost[-4:].any()
    np.testing.assert_allclose(boxes[-4:, :2], gt[-4:, :2], atol=3.0)
    boxes, lost = _run(frames, gt[0], NO_REDETECT)
    assert lost[-4:].all()
    assert np.all(np.abs(boxes[-4:, 0] - gt[-4:, 0]) > JUMP / 2)


def test_a_lookalike_of_other_colors_is_not_found():
    """What comes back has other colors (yellow and purple): the first model's votes or its
    Lambda gate refuse it, and the track stays lost."""
    frames, gt = leaving_target()
    other, _ = leaving_target(colors=((230, 230, 20), (200, 30, 200)))
    frames[BACK:] = other[BACK:]
    _, lost = _run(frames, gt[0], REDETECT)
    assert lost[BACK - 1:].all()


def test_each_gate_refuses_alone():
    """The two gates of :func:`redetect.detect`, each decisive alone: the red half of the
    target alone comes back (its blue half gone), 40 px to the right. It draws part of the first
    model's votes, above ``theta_v`` (measured 0.31), and matches less of its counts than
    ``occlusion`` (Lambda measured 0.25): the Lambda gate refuses it at the defaults, and it is
    found (at the red half) once ``occlusion`` is below its Lambda; with the Lambda gate off the
    vote gate refuses it once ``theta_v`` is above its vote."""
    frames, gt = leaving_target()
    half = frames[0].copy()
    half[50:70, 60:80] = frames[GONE, 50:70, 60:80]  # the field where the target was
    half[50:60, 100:120] = (220, 30, 30)  # its red half, 40 px to the right
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    state = jax.jit(vote.init, static_argnames="config")(
        jnp.asarray(frames[0]), jnp.asarray(gt[0], jnp.float32), hw, config=REDETECT,
        params=TRACKER.default_params())
    detect = jax.jit(redetect.detect, static_argnames="config")

    def run(**overrides):
        return detect(jnp.asarray(half), state.box, hw, state.first, state.redetect_ref,
                      state.gray, REDETECT, TRACKER.default_params(**overrides))

    d = run()
    vote_share, lam = float(d.vote), float(d.performance)
    params = TRACKER.default_params()
    assert float(params.theta_v) < vote_share < 0.9, vote_share
    assert 0.05 < lam < float(params.occlusion), lam
    assert not bool(d.found)
    found = run(occlusion=lam - 0.05)
    assert bool(found.found)
    np.testing.assert_allclose(np.asarray(found.center), [110.0, 55.0], atol=8.0)
    assert not bool(run(theta_v=vote_share + 0.05, occlusion=0.0).found)
    assert bool(run(theta_v=vote_share - 0.05, occlusion=0.0).found)
