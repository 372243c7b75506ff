"""The color tracker's update and state rules (dissertation 4.7, 4.8, 4.2.5) against hand-computed
cases, and a whole-sequence regression run long enough to feel a wrong model update.

The hand-made frame is a 20 x 20 px red square on a green background (60 x 60 px). With a
40 px window and stride 1 the search window (2x the box) maps 1:1 onto its pixels, the best
candidate and the silhouette are the square exactly, so the new votes are known by hand: target
all red, both surrounds all green. The stored models are set by hand too, so Lambda (eq. 4.7,
the intersection of the long-time histograms) and the blends (eq. 4.8) are computed below.
"""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.evaluation import sequence_metrics
from jvtrack.kernels import color_space as color_kernels
from jvtrack.kernels import correlation_filter
from jvtrack.trackers import color, driver

CFG = color.ColorConfig(window=40, stride=1, return_mask=True)
NUM_BINS = CFG.bins[0] * CFG.bins[1] * CFG.bins[2]
HW = jnp.array([60, 60], jnp.int32)
BOX = jnp.array([20.0, 20.0, 20.0, 20.0])  # the red square, image px
RED, GREEN, BLUE = ([220, 30, 30], [0, 160, 0], [30, 30, 220])
STEP = jax.jit(color.step, static_argnames="config")  # params traced: one compilation


def _bin(rgb):
    return int(color_kernels.rgb_bin_index(np.array(rgb, np.uint8), bins=CFG.bins))


R, G, B = _bin(RED), _bin(GREEN), _bin(BLUE)


def _counts(votes):
    """(B, 2) float32 (target, surround) votes from {bin: (t, s)}."""
    c = np.zeros((NUM_BINS, 2), np.float32)
    for k, v in votes.items():
        c[k] = v
    return c


@pytest.fixture(scope="module")
def frame():
    f = np.zeros((60, 60, 3), np.uint8)
    f[...] = GREEN
    f[20:40, 20:40] = RED
    return jnp.asarray(f)


# stored short-time model: the target was 60% red and 40% blue, the surround green
SHORT = _counts({R: (0.6, 0.0), B: (0.4, 0.0), G: (0.0, 1.0)})
# the new votes of the hand-made frame: target all red, surround all green (both models)
NEW = _counts({R: (1.0, 0.0), G: (0.0, 1.0)})


def _lambda(long_red, prior=0.005):
    """Eq. 4.7 by hand: the new long-time histogram is all red, so Lambda is the stored one's red
    share, eq. 4.2 ``T max(V, 0) / Z`` with ``V = (T - S) / (T + S + prior)`` (S = 0 for red
    and blue; green has T = 0)."""
    h_red = long_red * long_red / (long_red + prior)
    h_blue = (1 - long_red) * (1 - long_red) / (1 - long_red + prior)
    return h_red / (h_red + h_blue)


def _state(long_red, lost_count=0):
    """A hand-set state whose long-time target votes are ``long_red`` red, the rest blue."""
    long_ = _counts({R: (long_red, 0.0), B: (1.0 - long_red, 0.0), G: (0.0, 1.0)})
    m = CFG.window // CFG.filter_cell
    no_filter = correlation_filter.Filter(jnp.zeros((7, m, m // 2 + 1), jnp.complex64),
                                          jnp.zeros((m, m // 2 + 1), jnp.float32))
    return color.ColorState(BOX, jnp.asarray(SHORT), jnp.asarray(long_), jnp.ones(2),
                            jnp.int32(lost_count), jnp.float32(1.0), jnp.bool_(False),
                            no_filter, jnp.float32(0.0)), long_


def test_new_votes_are_the_square(frame):
    """The premise of the cases below: box, silhouette and new votes are the red square."""
    state, _ = _state(0.5)
    _, out = STEP(state, frame, HW, config=CFG, params=color.default_params())
    np.testing.assert_array_equal(np.asarray(out.box), np.asarray(BOX))
    expected = np.zeros((40, 40), bool)
    expected[10:30, 10:30] = True  # the square in the 2x window, 1:1 px
    np.testing.assert_array_equal(np.asarray(out.mask), expected)


def test_tracked_update_blends_towards_new_votes(frame):
    """Eq. 4.8: model <- (1 - rate) model + rate new, rate = learn x Lambda (4.7).

    By hand: the long-time histogram (eq. 4.2) of the new votes is all red; the stored one is
    red 0.5, blue 0.5 (equal T max(V, 0)), so Lambda = min(1, 0.5) + min(0, 0.5) = 0.5 >= 0.3:
    tracked. rate_s = 0.4 x 0.5 = 0.2, rate_l = 0.6 x 0.5 = 0.3 (neither 0.5, where a reversed
    blend would give the same numbers)."""
    state, long_ = _state(0.5, lost_count=3)
    params = color.default_params(learn_short=0.4, learn_long=0.6)
    new, out = STEP(state, frame, HW, config=CFG, params=params)
    assert float(out.score) == pytest.approx(0.5, abs=1e-6)
    assert int(out.status) == color.TRACKED and not bool(out.lost)
    np.testing.assert_allclose(np.asarray(new.short_counts), 0.8 * SHORT + 0.2 * NEW, atol=1e-6)
    np.testing.assert_allclose(np.asarray(new.long_counts), 0.7 * long_ + 0.3 * NEW, atol=1e-6)
    # the numbers themselves: red target votes 0.8 x 0.6 + 0.2 = 0.68, blue 0.8 x 0.4 = 0.32
    np.testing.assert_allclose(np.asarray(new.short_counts)[[R, B, G]],
                               [[0.68, 0.0], [0.32, 0.0], [0.0, 1.0]], atol=1e-6)
    np.testing.assert_allclose(np.asarray(new.long_counts)[[R, B, G]],
                               [[0.65, 0.0], [0.35, 0.0], [0.0, 1.0]], atol=1e-6)
    assert int(new.lost_count) == 0  # a tracked frame ends a lost run


def test_paper_learning_factor_is_lambda(frame):
    """Eq. 4.8 literally (learn = 1): rate = Lambda = 0.5 would hide a reversed blend, so the
    stored long model here is red 0.4, blue 0.6 -> Lambda = 0.3990 (eq. 4.2 with the prior),
    both rates Lambda."""
    state, long_ = _state(0.4)
    params = color.default_params(learn_short=1.0, learn_long=1.0)
    new, out = STEP(state, frame, HW, config=CFG, params=params)
    lam = _lambda(0.4)
    assert float(out.score) == pytest.approx(lam, abs=1e-6)
    np.testing.assert_allclose(np.asarray(new.short_counts), (1 - lam) * SHORT + lam * NEW,
                               atol=1e-6)
    np.testing.assert_allclose(np.asarray(new.long_counts), (1 - lam) * long_ + lam * NEW,
                               atol=1e-6)


def test_partial_keeps_models(frame):
    """4.2.5: lost_threshold <= Lambda = 0.197 < track_threshold: partially detected, models
    kept, the lost run neither reset nor extended."""
    state, long_ = _state(0.2, lost_count=2)
    new, out = STEP(state, frame, HW, config=CFG, params=color.default_params())
    assert float(out.score) == pytest.approx(_lambda(0.2), abs=1e-6)
    assert int(out.status) == color.PARTIAL and not bool(out.lost)
    np.testing.assert_array_equal(np.asarray(new.short_counts), SHORT)
    np.testing.assert_array_equal(np.asarray(new.long_counts), long_)
    assert int(new.lost_count) == 2


def test_lost_keeps_models_and_box(frame):
    """Lambda = 0.046 < lost_threshold: lost, models and box kept, the lost run grows."""
    state, long_ = _state(0.05, lost_count=2)
    moved = np.zeros((60, 60, 3), np.uint8)
    moved[...] = GREEN
    moved[24:44, 26:46] = RED  # the target moved: a lost frame must not follow it
    new, out = STEP(state, jnp.asarray(moved), HW, config=CFG, params=color.default_params())
    assert float(out.score) == pytest.approx(_lambda(0.05), abs=1e-6)
    assert int(out.status) == color.LOST and bool(out.lost)
    np.testing.assert_array_equal(np.asarray(new.short_counts), SHORT)
    np.testing.assert_array_equal(np.asarray(new.long_counts), long_)
    np.testing.assert_array_equal(np.asarray(new.box), np.asarray(BOX))
    assert int(new.lost_count) == 3


def test_redetection_window_and_states(frame):
    """After redetect_after lost frames the window is the whole image; there a partial Lambda
    counts as lost (the box is not moved), and a tracked one ends the run."""
    state, long_ = _state(0.2, lost_count=CFG.redetect_after)
    new, out = STEP(state, frame, HW, config=CFG, params=color.default_params())
    np.testing.assert_array_equal(np.asarray(out.window), [0.0, 0.0, 60.0, 60.0])
    assert float(out.score) == pytest.approx(_lambda(0.2), abs=1e-6)
    assert int(out.status) == color.LOST
    np.testing.assert_array_equal(np.asarray(new.long_counts), long_)
    assert int(new.lost_count) == CFG.redetect_after + 1
    state, _ = _state(0.5, lost_count=CFG.redetect_after)
    new, out = STEP(state, frame, HW, config=CFG, params=color.default_params())
    assert int(out.status) == color.TRACKED and int(new.lost_count) == 0


def test_football1_whole_sequence_auc(shared_data):
    """All 74 frames of Football1: long enough for a wrong model update to lose the target
    (a reversed eq. 4.8 blend measured 0.203 in issue 13, 0.214 with learn_short 0.15)."""
    from jvtrack.sequences import load_frames, load_sequence

    seq = load_sequence(shared_data("tracking", "Football1"))
    frames = load_frames(seq)  # (74, 288, 352, 3)
    out = driver.track_sequence(color.TRACKER, jnp.asarray(frames),
                                jnp.asarray(seq.boxes[0], jnp.float32),
                                jnp.int32(frames.shape[0]),
                                jnp.asarray(frames.shape[1:3], jnp.int32),
                                config=color.DEFAULT, params=color.default_params())
    boxes = np.concatenate([seq.boxes[:1], np.asarray(out.box)])
    # measured 0.586 (all 74 frames, DEFAULT, default_params; the same call as here, printed by
    # float(sequence_metrics(boxes, seq.boxes).auc) in a script, 2026-12-18)
    assert float(sequence_metrics(boxes, seq.boxes).auc) > 0.55
