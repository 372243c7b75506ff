"""The vote tracker's performance measure, update and gates (dissertation 5.7, 5.10, 5.11, the
theta_v vote gate) and its correlation filter's update and search against hand-computed cases.
The chapter-5 rules run without the filter (``appearance=False``), so that each rule alone
decides the case; the filter's rules run with the defaults.

Hand-made frames: a 20 x 20 px red square on green (120 x 120 px). The window is 2.8 x the box
= 56 image px resampled to 96 px, so one window px is 56 / 96 image px.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import boxes as box_geometry
from jvtrack.kernels import correlation_filter
from jvtrack.kernels.color_space import rgb_bin_index
from jvtrack.trackers import vote
from jvtrack.trackers.vote import appearance, cells, model, window

CFG = dataclasses.replace(vote.DEFAULT, appearance=False)  # chapter 5's observations only
G = cells.fine_levels(base=CFG.base, depth=CFG.depth)  # fine HSV levels per axis
HW = jnp.array([120, 120], jnp.int32)
BOX = jnp.array([50.0, 50.0, 20.0, 20.0])
RED, GREEN, BLUE, YELLOW, GRAY, PURPLE = ([220, 30, 30], [0, 160, 0], [30, 30, 220],
                                          [230, 230, 20], [128, 128, 128], [200, 30, 200])
INIT = jax.jit(vote.init, static_argnames="config")
STEP = jax.jit(vote.step, static_argnames="config")  # params traced: one compilation
WINDOW_PX = CFG.window_ratio * 20.0 / CFG.window  # image px per window px


def _bin(rgb):
    return int(rgb_bin_index(np.array(rgb, np.uint8), bins=(G, G, G)))


R, GR, B, Y, PU = _bin(RED), _bin(GREEN), _bin(BLUE), _bin(YELLOW), _bin(PURPLE)


def _frame(dx=0, occluded_columns=0):
    """Green frame, red square at x 50+dx .. 69+dx, y 50 .. 69; its first columns gray."""
    f = np.zeros((120, 120, 3), np.uint8)
    f[...] = GREEN
    f[50:70, 50 + dx:70 + dx] = RED
    f[50:70, 50 + dx:50 + dx + occluded_columns] = GRAY
    return jnp.asarray(f)


@pytest.fixture(scope="module")
def first():
    return INIT(_frame(), BOX, HW, config=CFG, params=vote.default_params())


def test_performance_and_trust_by_hand():
    """Eq. 5.10 and 5.7 on hand-made counts: old target red 100, blue 50 (both unique: no
    background votes), background green 1000. New target red 60, blue 0:
    Lambda = (min(100, 60) + min(50, 0)) / 150 = 0.4; trust ratios (n_old + 1) / (n_new + 1):
    red 101 / 61 = 1.66 (kept), blue 51 / 1 > theta_h = 3 (dropped). New red 400: red 101 / 401
    < theta_l = 1/3 (dropped), Lambda = (100 + 0) / 150."""
    f = G**3
    params = vote.default_params()
    old_t, old_b = np.zeros(f, np.float32), np.zeros(f, np.float32)
    old_t[R], old_t[B], old_b[GR] = 100.0, 50.0, 1000.0
    table = cells.build_cells(jnp.asarray(old_t), jnp.asarray(old_b), base=CFG.base,
                              depth=CFG.depth, theta_u=params.theta_u,
                              min_count=params.min_count)
    cell_red, cell_blue = int(table.cell_of_bin[R]), int(table.cell_of_bin[B])
    lam_of = jax.jit(model.performance, static_argnames="config")
    untrusted_of = jax.jit(model.untrusted, static_argnames="config")
    for new_red, lam, dropped in ((60.0, 0.4, [cell_blue]),
                                  (400.0, 100 / 150, sorted([cell_red, cell_blue]))):
        new_t = np.zeros(f, np.float32)
        new_t[R] = new_red
        got = lam_of(table, jnp.asarray(old_t), jnp.asarray(new_t), CFG, params)
        untrusted = untrusted_of(table, jnp.asarray(new_t), CFG, params)
        assert float(got) == pytest.approx(lam, abs=1e-6)
        assert np.flatnonzero(np.asarray(untrusted)).tolist() == dropped


def test_intersection_by_hand():
    """The pooled intersection of 5.10: counts pooled onto the lambda_grid^3 grid (4^3: blocks
    of 8^3 fine bins), on the masked bins only. Reference red 10, blue 5; new 4 in a bin next to
    red (same coarse bin), blue 20: (min(10, 4) + min(5, 20)) / 15 = 0.6. With the bin next to
    red left out of the mask: (0 + 5) / 15; an empty reference: 0."""
    f = G**3
    near_red = R + 1 if (R + 1) % 8 else R - 1  # the next hue bin, in red's block of 8
    ref, new = np.zeros(f, np.float32), np.zeros(f, np.float32)
    ref[R], ref[B], new[near_red], new[B] = 10.0, 5.0, 4.0, 20.0
    mask = np.zeros(f, bool)
    mask[[R, B, near_red]] = True
    got = jax.jit(model.intersection, static_argnames="config")
    assert float(got(ref, new, mask, CFG)) == pytest.approx(0.6, abs=1e-6)
    mask[near_red] = False
    assert float(got(ref, new, mask, CFG)) == pytest.approx(5 / 15, abs=1e-6)
    assert float(got(np.zeros(f, np.float32), new, mask, CFG)) == 0.0


def test_update_blends_towards_new_counts(first):
    """Eq. 5.11: model <- (1 - rate) model + rate new, rate = Lambda ** k (k = learn_power).

    Hand-set bins the frame does not hold (new count 0) must keep (1 - rate) of their stored
    counts: a blue target count 1.5 (its trust ratio 2.5 / 1 < theta_h: kept) and a yellow
    background count 40. The reference vote peak blends the same way towards this frame's peak
    (= vote x reference). A purple target count 30 (ratio 31 / 1 > theta_h) is dropped (5.7)."""
    target = first.target.at[B].set(1.5).at[PU].set(30.0)
    state = first._replace(target=target, background=first.background.at[Y].set(40.0))
    params = vote.default_params(learn_power=1.0)
    new, out = STEP(state, _frame(dx=6), HW, config=CFG, params=params)
    rate = float(out.score)  # k = 1
    assert not bool(out.lost) and 0.8 < rate < 1.0  # (measured 0.97: the target moved 6 px)
    assert float(new.target[B]) == pytest.approx((1 - rate) * 1.5, rel=1e-4)
    assert float(new.background[Y]) == pytest.approx((1 - rate) * 40.0, rel=1e-4)
    assert float(new.target[PU]) == 0.0
    ref = float(state.vote_ref)
    assert float(new.vote_ref) == pytest.approx((1 - rate) * ref + rate * float(out.vote) * ref,
                                                rel=1e-4)
    # k = 2 (the default): rate = Lambda ** 2
    new, out = STEP(state, _frame(dx=6), HW, config=CFG, params=vote.default_params())
    rate = float(out.score) ** 2
    assert float(new.background[Y]) == pytest.approx((1 - rate) * 40.0, rel=1e-4)


def test_occluded_frame_keeps_the_model(first):
    """Lambda < occlusion: lost, no update (5.11) and no cell dropped (5.7), the scale kept.
    16 of the 20 columns are occluded, so Lambda is low but not 0 (at 0 the learning factor
    Lambda ** k is 0 anyway and the gate would not be tested)."""
    params = vote.default_params()
    new, out = STEP(first, _frame(occluded_columns=16), HW, config=CFG, params=params)
    assert 0.0 < float(out.score) < float(params.occlusion)
    assert bool(out.lost) and int(out.status) == vote.LOST and bool(new.lost)
    for name in ("target", "background", "codebook", "vote_ref"):
        np.testing.assert_array_equal(np.asarray(getattr(new, name)),
                                      np.asarray(getattr(first, name)), err_msg=name)
    np.testing.assert_array_equal(np.asarray(out.box[2:]), np.asarray(BOX[2:]))


def test_vote_gate_theta_v(first):
    """The target moves 6 image px = 10.3 window px. With the vote trusted (vote >= theta_v)
    the search is centered on the vote peak and the box follows; with theta_v above the vote
    the search is centered on the motion prediction (zero-mean motion: the previous center) and
    can move at most search_radius = 6 window px = 3.5 image px."""
    trusted_new, trusted = STEP(first, _frame(dx=6), HW, config=CFG,
                                params=vote.default_params())
    assert float(trusted.vote) >= 0.2
    assert float(trusted.box[0]) - 50.0 > 5.0  # measured 6.1
    params = vote.default_params(theta_v=float(trusted.vote) + 0.01)
    _, gated = STEP(first, _frame(dx=6), HW, config=CFG, params=params)
    assert float(gated.vote) == pytest.approx(float(trusted.vote), rel=1e-5)
    move = np.abs(np.asarray(gated.box[:2]) - np.asarray(first.box[:2]))
    assert np.all(move <= CFG.search_radius * WINDOW_PX + 1e-3)


FILTERED = vote.DEFAULT


@pytest.fixture(scope="module")
def first_filtered():
    return INIT(_frame(), BOX, HW, config=FILTERED, params=vote.default_params())


def test_filter_learns_at_its_rate_and_not_while_lost(first_filtered):
    """The correlation filter is a running mean (1 - rate) old + rate new, ``rate`` =
    ``filter_rate`` on a tracked frame, the new filter learned from this frame's window with the
    label peaked on the found center (and the found box as its support); on an occluded (lost)
    frame it is kept as it is."""
    state = first_filtered
    frame = _frame(dx=6)
    for rate in (0.025, 0.5):
        params = vote.default_params(filter_rate=rate)
        new, out = STEP(state, frame, HW, config=FILTERED, params=params)
        assert not bool(out.lost)
        wbox = window.image_box(state.box, FILTERED)
        center = box_geometry.points_to_window(box_geometry.center(out.box)[None], wbox,
                                               out_hw=(CFG.window, CFG.window))[0]
        rgb, inside = window.crop(frame, state.box, HW, FILTERED)
        feats = appearance.features(rgb, FILTERED)
        size = out.box[2:] / state.box[2:] * FILTERED.box_px
        learned = appearance.train(feats, inside, center, size, FILTERED, params)
        want = correlation_filter.blend(state.appearance, learned, rate)
        for got, ref in zip(new.appearance, want):
            scale = float(jnp.max(jnp.abs(ref)))
            np.testing.assert_allclose(np.asarray(got), np.asarray(ref), atol=1e-4 * scale)
    lost, out = STEP(state, _frame(occluded_columns=16), HW, config=FILTERED,
                     params=vote.default_params())
    assert bool(out.lost)
    for got, ref in zip(lost.appearance, state.appearance):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(ref))


def test_filter_places_the_search_where_the_votes_are_not_trusted(first_filtered):
    """As in test_vote_gate_theta_v, theta_v above the vote: the search around the motion
    prediction reaches 6 window px = 3.5 image px, less than the 6 px move; with the filter the
    candidates around its peak (the square's edges, 10.3 window px away) let the box follow."""
    params = vote.default_params()
    _, trusted = STEP(first_filtered, _frame(dx=6), HW, config=FILTERED, params=params)
    gated = vote.default_params(theta_v=float(trusted.vote) + 0.01)
    _, near = STEP(first_filtered, _frame(dx=6), HW,
                   config=CFG, params=gated)
    assert abs(float(near.box[0]) - 50.0) <= CFG.search_radius * WINDOW_PX + 1e-3
    _, followed = STEP(first_filtered, _frame(dx=6), HW, config=FILTERED, params=gated)
    assert abs(float(followed.box[0]) - 56.0) < 1.0, followed.box  # measured
