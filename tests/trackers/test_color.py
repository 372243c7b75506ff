"""The chapter-4 color tracker: accuracy on the synthetic and a real sequence, jit == eager, no
retracing, padded batches == single runs, the track-ability verdict."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.evaluation import sequence_metrics
from jvtrack.synthetic import make_sequence
from jvtrack.trackers import color, driver, trackability

PARAMS = color.default_params()
CFG = color.DEFAULT


def _track(frames, box, hw=None, length=None, tracker=color.TRACKER):
    frames = jnp.asarray(frames)
    hw = frames.shape[1:3] if hw is None else hw
    length = frames.shape[0] if length is None else length
    return driver.track_sequence(
        tracker,
        frames,
        jnp.asarray(box, jnp.float32),
        jnp.int32(length),
        jnp.asarray(hw, jnp.int32),
        config=CFG,
        params=PARAMS,
    )


T, H, W = 40, 96, 128  # every full-length run below has this shape: one compilation
TRACES = []


def _counting_init(*args, **kwargs):
    TRACES.append(1)
    return color.init(*args, **kwargs)


COUNTING = color.TRACKER._replace(init=_counting_init)


@pytest.fixture(scope="module")
def synthetic():
    return make_sequence(num_frames=T, height=H, width=W)


@pytest.fixture(scope="module")
def synthetic_out(synthetic):
    return _track(synthetic.frames, synthetic.boxes[0], tracker=COUNTING)


def test_synthetic_auc(synthetic, synthetic_out):
    out = synthetic_out
    assert (
        out.box.shape == (T - 1, 4) and out.score.shape == (T - 1,) and out.lost.dtype == jnp.bool_
    )
    boxes = np.concatenate([synthetic.boxes[:1], np.asarray(out.box)])
    # measured 0.424 (40 frames, 96 x 128, DEFAULT, default_params)
    assert float(sequence_metrics(boxes, synthetic.boxes).auc) > 0.35
    score = np.asarray(out.score)
    assert np.all((score >= 0) & (score <= 1 + 1e-6))
    np.testing.assert_array_equal(np.asarray(out.lost), np.asarray(out.status) == color.LOST)


def test_no_retracing(synthetic, synthetic_out):
    traced = len(TRACES)
    assert traced >= 1  # the fixture's run traced init
    again = _track(synthetic.frames[::-1].copy(), synthetic.boxes[-1], tracker=COUNTING)
    assert len(TRACES) == traced  # same shapes, new values: no retrace
    assert again.box.shape == synthetic_out.box.shape


def test_jit_equals_eager(synthetic):
    frames = jnp.asarray(synthetic.frames[:3])
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    box = jnp.asarray(synthetic.boxes[0])
    cfg = color.ColorConfig(window=24, return_mask=True)  # small window: cheaper eager run
    init = jax.jit(color.init, static_argnames="config")
    step = jax.jit(color.step, static_argnames="config")
    s_e = color.init(frames[0], box, hw, config=cfg, params=PARAMS)
    s_j = init(frames[0], box, hw, config=cfg, params=PARAMS)
    for t in range(1, 2):
        s_e, o_e = color.step(s_e, frames[t], hw, config=cfg, params=PARAMS)
        s_j, o_j = step(s_j, frames[t], hw, config=cfg, params=PARAMS)
        np.testing.assert_allclose(np.asarray(o_j.box), np.asarray(o_e.box), atol=1e-3)
        np.testing.assert_allclose(np.asarray(o_j.score), np.asarray(o_e.score), atol=1e-4)
        assert int(o_j.status) == int(o_e.status)
        assert o_j.mask.shape == (cfg.window, cfg.window) and o_j.window.shape == (4,)
        np.testing.assert_array_equal(np.asarray(o_j.mask), np.asarray(o_e.mask))


def test_batch_equals_single_runs(synthetic, synthetic_out):
    short = make_sequence(num_frames=30, height=H, width=W, seed=3)
    short_frames = short.frames[:, 8:88, 10:120]  # 30 frames of 80 x 110
    short_box = short.boxes[0] - np.array([10, 8, 0, 0], np.float32)
    batch = np.zeros((2, T, H, W, 3), np.uint8)
    batch[0] = synthetic.frames
    batch[1, :30, :80, :110] = short_frames
    out = driver.track_batch(
        COUNTING,
        jnp.asarray(batch),
        jnp.asarray(np.stack([synthetic.boxes[0], short_box])),
        jnp.asarray([T, 30], jnp.int32),
        jnp.asarray([[H, W], [80, 110]], jnp.int32),
        config=CFG,
        params=PARAMS,
    )
    single = _track(short_frames, short_box, tracker=COUNTING)
    # vmapped and unbatched steps differ by float rounding that tracking amplifies (driver's
    # docstring: up to 2.5 px on the shared sequences); here measured 2.0 px at most (frames 23
    # and 24 of the first sequence, default params), 0.6 px elsewhere
    np.testing.assert_allclose(np.asarray(out.box[0]), np.asarray(synthetic_out.box), atol=2.5)
    np.testing.assert_allclose(np.asarray(out.box[1, :29]), np.asarray(single.box), atol=1.0)
    np.testing.assert_array_equal(np.asarray(out.status[1, :29]), np.asarray(single.status))
    # padding frames repeat the last real output
    np.testing.assert_array_equal(
        np.asarray(out.box[1, 29:]), np.repeat(np.asarray(out.box[1, 28:29]), 10, 0)
    )


def test_trackability_verdicts():
    rng = np.random.default_rng(0)
    easy = np.zeros((90, 120, 3), np.uint8)
    easy[..., 1] = 160  # green background
    easy[30:60, 40:80] = [220, 30, 30]  # red target
    box = jnp.array([40.0, 30.0, 40.0, 30.0])
    hw = jnp.array([90, 120])
    check = jax.jit(lambda f, b: color.trackability(f, b, hw, config=CFG, params=PARAMS))
    t = check(easy, box)
    assert float(t.score) > 0.9 and int(t.verdict) == trackability.TRACKABLE
    noise = rng.integers(0, 256, (90, 120, 3), dtype=np.uint8)  # target = background in law
    t = check(noise, box)
    assert float(t.score) < 0.2 and int(t.verdict) == trackability.CANNOT_BE_TRACKED
    # the score is kept in the state from init
    state = jax.jit(color.init, static_argnames="config")(
        jnp.asarray(easy), box, hw, config=CFG, params=PARAMS
    )
    assert float(state.trackability) > 0.9


def test_bad_config():
    with pytest.raises(ValueError, match="surround"):
        color.ColorConfig(surround=(1.0, 1.0))
    with pytest.raises(ValueError, match="unknown"):
        color.default_params(sigma=1.0)


def test_shared_sequence_auc(shared_data):
    from jvtrack.sequences import load_frames, load_sequence

    # 96 x 128 frames: the compiled shape of the tests above
    seq = load_sequence(shared_data("tracking", "Girl"))
    frames = load_frames(seq)[:T]
    gt = seq.boxes[:T]
    out = _track(frames, gt[0], tracker=COUNTING)
    boxes = np.concatenate([gt[:1], np.asarray(out.box)])
    # measured 0.700 on Girl's first 40 frames (DEFAULT, default_params, 2026-12-18)
    assert float(sequence_metrics(boxes, gt).auc) > 0.6
