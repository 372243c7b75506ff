"""The unique feature vote tracker (chapter 5): accuracy on the synthetic and a shared sequence,
jit == eager, batch == loop, no retracing, the track-ability check."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack import evaluation, sequences, synthetic
from jvtrack.kernels import boxes as box_geometry
from jvtrack.kernels import hough
from jvtrack.trackers import driver, get_tracker, trackability, vote
from jvtrack.trackers.vote import voting, window

TRACKER = get_tracker("vote")
CFG = vote.DEFAULT


SYNTHETIC_AUC = 0.72  # measured 0.770 (first 50 frames of make_sequence(), the defaults)
CROSSING_AUC = 0.64  # measured 0.680 (first 60 frames of Crossing, the defaults)


JIT_INIT = jax.jit(lambda f, b, hw, p: vote.init(f, b, hw, config=CFG, params=p))
JIT_STEP = jax.jit(lambda s, f, hw, p: vote.step(s, f, hw, config=CFG, params=p))


def _track(frames, box, params=None):
    params = TRACKER.default_params() if params is None else params
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    out = driver.track_sequence(
        TRACKER, frames, box, jnp.int32(frames.shape[0]), hw, config=CFG, params=params
    )
    return out, np.concatenate([np.asarray(box, np.float32)[None], np.asarray(out.box)])


@pytest.fixture(scope="module")
def small():
    """Two short small synthetic sequences of one shape."""
    return [synthetic.make_sequence(num_frames=12, height=96, width=128, seed=s) for s in (0, 1)]


@pytest.fixture(scope="module")
def synthetic_run():
    seq = synthetic.make_sequence()  # 150 frames of 240 x 320; the first 50 are tracked
    frames, boxes = seq.frames[:50], seq.boxes[:50]
    out, pred = _track(frames, boxes[0])
    return boxes, out, pred


def test_synthetic_accuracy(synthetic_run):
    boxes, out, pred = synthetic_run
    auc = float(evaluation.sequence_metrics(pred, boxes).auc)
    assert auc > SYNTHETIC_AUC, auc
    assert np.all(np.isfinite(pred))
    assert out.score.shape == (49,) and out.lost.dtype == bool
    assert np.all((np.asarray(out.score) >= 0) & (np.asarray(out.score) <= 1))


def test_shared_sequence_accuracy(shared_data):
    seq = sequences.load_sequence(shared_data("tracking", "Crossing"))
    frames = sequences.load_frames(seq)[:60]
    gt = seq.boxes[:60].astype(np.float32)
    _, pred = _track(frames, gt[0])
    auc = float(evaluation.sequence_metrics(pred, gt).auc)
    assert auc > CROSSING_AUC, auc


def test_init_history_matches_step_coordinates(small):
    """The first history row holds the center as step writes it, so a box that does not move
    makes no change in the motion model."""
    seq = small[0]
    hw = jnp.asarray(seq.frames.shape[1:3], jnp.int32)
    box = jnp.asarray(seq.boxes[0], jnp.float32)
    state = JIT_INIT(seq.frames[0], box, hw, TRACKER.default_params())
    center, size = state.history[-1, :2], state.history[-1, 2:]
    unmoved = box_geometry.points_to_image(
        window.center(CFG)[None], window.image_box(box, CFG), out_hw=(CFG.window, CFG.window)
    )[0]
    np.testing.assert_allclose(np.asarray(center), np.asarray(unmoved), atol=1e-4)
    np.testing.assert_allclose(
        np.asarray(box_geometry.from_center(center, size)), np.asarray(box), atol=1e-4
    )


def test_first_box_is_the_map_state_of_the_first_frame(small):
    """Tracking the first frame again keeps the first box, even with a likelihood much sharper
    than the scale prior: the contrast is of the box ``core`` times the candidate, the size at
    which the first frame's contrast is the largest. The rule is the contrast's, so the filter
    is off: its scale observation, learned from the box's support and read on whole windows at
    0.95-1.05, need not peak at 1 (this box is at the image's corner, where the scaled windows
    replicate different borders): with its defaults the box moves by at most one scale step."""
    seq = small[1]
    hw = jnp.asarray(seq.frames.shape[1:3], jnp.int32)
    box = jnp.asarray(seq.boxes[0], jnp.float32)
    plain = dataclasses.replace(CFG, appearance=False)
    init = jax.jit(functools.partial(vote.init, config=plain))
    step = jax.jit(functools.partial(vote.step, config=plain))
    loose = TRACKER.default_params(temperature=0.01, scale_floor=0.5)
    state = init(seq.frames[0], box, hw, params=loose)
    core = np.asarray(state.core)
    assert np.all((core >= min(CFG.core_scales)) & (core <= max(CFG.core_scales)))
    assert 0.0 < float(state.contrast) <= 2.0
    _, out = step(state, seq.frames[0], hw, params=loose)
    np.testing.assert_allclose(np.asarray(out.box[2:]), np.asarray(box[2:]), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(out.box[:2]), np.asarray(box[:2]), atol=1.5)
    default = TRACKER.default_params()
    _, out = JIT_STEP(JIT_INIT(seq.frames[0], box, hw, default), seq.frames[0], hw, default)
    # measured 0.975: one step of CFG.scales
    np.testing.assert_allclose(np.asarray(out.box[2:]), np.asarray(box[2:]), rtol=0.026)
    np.testing.assert_allclose(np.asarray(out.box[:2]), np.asarray(box[:2]), atol=1.5)


def test_vote_log_likelihood_hand_computed():
    """``vote_weight * log(score(u) / peak)`` at the candidate's nearest pixel (clipped to the
    window), floored at 1e-3 of the peak."""
    scores = np.zeros((6, 8), np.float32)
    scores[3, 5], scores[2, 4], scores[0, 7] = 2.0, 1.0, 0.5
    peak = hough.peak(scores)
    centers = jnp.asarray([[5.0, 3.0], [4.2, 1.8], [1.0, 1.0], [9.0, -2.0]], jnp.float32)
    params = TRACKER.default_params(vote_weight=0.5)
    got = voting.log_likelihood(jnp.asarray(scores), peak, centers, params)
    want = 0.5 * np.log([1.0, 0.5, 1e-3, 0.25])  # the last one clipped to pixel (7, 0)
    np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5)


def test_scan_equals_jitted_steps(small):
    """The scan driver gives what init and step give called one by one (each jitted; the kernels'
    tests compare jit with eager, which is too slow to run op by op for the whole tracker)."""
    seq = small[0]
    hw = jnp.asarray(seq.frames.shape[1:3], jnp.int32)
    params = TRACKER.default_params()
    out, _ = _track(seq.frames, seq.boxes[0])
    state = JIT_INIT(seq.frames[0], seq.boxes[0], hw, params)
    for t in range(1, 4):
        state, step_out = JIT_STEP(state, seq.frames[t], hw, params)
        np.testing.assert_allclose(
            np.asarray(step_out.box), np.asarray(out.box[t - 1]), rtol=1e-4, atol=1e-3
        )
        np.testing.assert_allclose(float(step_out.score), float(out.score[t - 1]), atol=1e-4)


def test_batch_equals_loop_and_no_retracing(small):
    frames = np.stack([s.frames for s in small])
    boxes = np.stack([s.boxes[0] for s in small])
    lengths = jnp.asarray([12, 9], jnp.int32)  # the second is padded after 9 frames
    hws = jnp.asarray([[96, 128], [96, 128]], jnp.int32)
    params = TRACKER.default_params()
    batch = driver.track_batch(TRACKER, frames, boxes, lengths, hws, config=CFG, params=params)
    for i, n in enumerate((12, 9)):  # same shapes as test_jit_equals_eager's run: one compile
        one = driver.track_sequence(
            TRACKER, frames[i], boxes[i], jnp.int32(n), hws[i], config=CFG, params=params
        )
        np.testing.assert_allclose(
            np.asarray(batch.box[i]), np.asarray(one.box), rtol=1e-4, atol=1e-3
        )
    # padding frames repeat the last real output
    np.testing.assert_allclose(
        np.asarray(batch.box[1, 8:]), np.repeat(np.asarray(batch.box[1, 7:8]), 3, 0)
    )
    before = driver._track_batch_one_device._cache_size()
    driver.track_batch(TRACKER, frames[::-1], boxes[::-1], lengths, hws, config=CFG, params=params)
    assert driver._track_batch_one_device._cache_size() == before


def test_trackability_verdicts(small):
    seq = small[0]
    hw = jnp.asarray(seq.frames.shape[1:3], jnp.int32)
    params = TRACKER.default_params()
    check = vote.trackability(seq.frames[0], seq.boxes[0], hw, config=CFG, params=params)
    assert 0.2 < float(check.score) <= 1.0  # an orange target on a clutter without orange
    assert trackability.VERDICTS[int(check.verdict)] in ("tracked", "may be tracked")
    # a box on a uniform gray image: no unique colors
    gray = np.full((96, 128, 3), 120, np.uint8)
    flat = vote.trackability(
        gray, np.array([40, 30, 20, 20], np.float32), hw, config=CFG, params=params
    )
    assert float(flat.score) <= 0.0 and int(flat.verdict) == trackability.CANNOT_BE_TRACKED


def test_params_and_config_are_checked():
    with pytest.raises(ValueError, match="unknown VoteParams"):
        vote.default_params(theta_x=1.0)
    with pytest.raises(ValueError, match="VoteConfig"):
        vote.VoteConfig(window=4)
    assert TRACKER.name == "vote" and TRACKER.default_config is CFG
    assert float(TRACKER.default_params().theta_u) == pytest.approx(0.05)
    assert float(TRACKER.default_params().theta_v) == pytest.approx(0.2)


def test_paper_preset_is_chapter_5_alone():
    """``PAPER`` is the dissertation's tracker (no correlation filter, which chapter 5 does not
    have); ``DEFAULT`` adds the filter; every other field is the same."""
    assert not vote.PAPER.appearance and vote.DEFAULT.appearance
    assert dataclasses.replace(vote.DEFAULT, appearance=False) == vote.PAPER
