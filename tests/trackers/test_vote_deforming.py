"""The vote tracker's rules for deforming targets (issue 30 item 4, decision record 49): the vote
reliability of each level-0 cell (``vote_reliability``) and the sharpness weights of the votes
and the filter (``sharpness_weighting``), by hand and each against its reversed rule.

Hand-made frames: a target of a rigid top half (30 x 20 px: red, yellow and purple thirds) and
a blue "limb" (14 x 20 px) that swings along the bottom half (+-11 px, 8 frames a period, out of
the box by up to 4 px), the whole target drifting 1 px a frame right on green.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import boxes as box_geometry
from jvtrack.kernels import hough
from jvtrack.kernels.color_space import rgb_bin_index
from jvtrack.trackers import vote
from jvtrack.trackers.vote import cells, model, reliability, sharpness, voting, window

RELIABLE = dataclasses.replace(vote.DEFAULT, appearance=False, vote_reliability=True)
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


def _cell(rgb):
    g = cells.fine_levels(base=RELIABLE.base, depth=RELIABLE.depth)
    fine = int(rgb_bin_index(np.array(rgb, np.uint8), bins=(g, g, g)))
    return int(cells.fine_to_level(base=RELIABLE.base, depth=RELIABLE.depth, level=0)[fine])


def _maps(entries, unique):
    """PixelMaps of a window whose (N, N) ``unique`` pixels (d = 1) have (N, N, K) ``entries``."""
    n = RELIABLE.window
    table = cells.build_cells(jnp.zeros(cells.fine_levels(base=RELIABLE.base,
                                                          depth=RELIABLE.depth) ** 3),
                              jnp.zeros(cells.fine_levels(base=RELIABLE.base,
                                                          depth=RELIABLE.depth) ** 3),
                              base=RELIABLE.base, depth=RELIABLE.depth, theta_u=0.05,
                              min_count=8.0)
    return model.PixelMaps(uniqueness=jnp.ones((n, n)), unique=jnp.asarray(unique),
                           entries=jnp.asarray(entries, jnp.float32), table=table)


def test_agreement_by_hand():
    """One voting pixel at (60, 50) whose cell's R-table holds entry 12 (the box's middle, offset
    (0, 0)) with 10 counts and entry 24 (bottom right, offset (2/5, 2/5) B = (13.7, 13.7) px)
    with 2. With the found center at the pixel, its displacement (0, 0) lies in entry 12's
    rectangle: agreement 1. With the center 13.7 px up-left, it lies in entry 24's: 2 / 10 =
    0.2 (entry 12's rectangle is 10.3 px away per axis, exp(-2 * 10.3^2 / (2 * 3.4^2)) ~ 1e-4).
    A pixel that does not vote agrees 0."""
    n, k = RELIABLE.window, RELIABLE.codebook**2
    entries = np.zeros((n, n, k), np.float32)
    entries[50, 60, 12], entries[50, 60, 24] = 10.0, 2.0
    unique = np.zeros((n, n), bool)
    unique[50, 60] = True
    maps = _maps(entries, unique)
    size = jnp.full((2,), RELIABLE.box_px)
    agree = jax.jit(reliability.agreement, static_argnames="config")
    params = vote.default_params()
    at = agree(maps, jnp.array([60.0, 50.0]), size, RELIABLE, params)
    assert float(at[50, 60]) == pytest.approx(1.0, abs=1e-6)
    assert float(jnp.sum(at)) == pytest.approx(1.0, abs=1e-6)  # no other pixel agrees
    off = 0.4 * RELIABLE.box_px
    at = agree(maps, jnp.array([60.0 - off, 50.0 - off]), size, RELIABLE, params)
    assert float(at[50, 60]) == pytest.approx(0.2, abs=1e-3)


def test_update_blends_voting_cells_only():
    """A cell with voting pixels blends towards their mean agreement at the rate (5.11's
    learning factor); a cell without keeps its reliability; rate 0 (lost) keeps all."""
    n, k = RELIABLE.window, RELIABLE.codebook**2
    entries = np.zeros((n, n, k), np.float32)
    entries[50, 60, 12], entries[50, 61, 24] = 10.0, 10.0  # agree 1 and ~0 at center (60, 50)
    unique = np.zeros((n, n), bool)
    unique[50, 60:62] = True
    maps = _maps(entries, unique)
    bins = np.zeros((n, n), np.int32)  # every pixel in fine bin 0: level-0 cell 0
    old = jnp.full((RELIABLE.base**3,), 0.5)
    upd = jax.jit(reliability.update, static_argnames="config")
    params = vote.default_params()
    size = jnp.full((2,), RELIABLE.box_px)
    new = upd(old, maps, bins, jnp.array([60.0, 50.0]), size, 0.4, RELIABLE, params)
    agreed = (1.0 + float(reliability.agreement(maps, jnp.array([60.0, 50.0]), size, RELIABLE,
                                                params)[50, 61])) / 2
    assert float(new[0]) == pytest.approx(0.6 * 0.5 + 0.4 * agreed, abs=1e-6)
    np.testing.assert_array_equal(np.asarray(new[1:]), np.asarray(old[1:]))
    same = upd(old, maps, bins, jnp.array([60.0, 50.0]), size, 0.0, RELIABLE, params)
    np.testing.assert_array_equal(np.asarray(same), np.asarray(old))


@pytest.fixture(scope="module")
def limb_run():
    """The tracker with vote reliability over 16 frames of the swinging limb: its last state."""
    params = vote.default_params()
    state = INIT(_frame(0), BOX, HW, config=RELIABLE, params=params)
    errors = []
    for t in range(1, 17):
        state, out = STEP(state, _frame(t), HW, config=RELIABLE, params=params)
        errors.append(float(out.box[0]) - (45 + t))
    return state, np.asarray(errors)


def test_reliability_higher_on_the_rigid_part(limb_run):
    """The rigid half's cells keep their say, the limb's loses it (measured 0.88-0.93 and 0.60;
    the reversed rule, reliability from disagreement, would order them the other way); every
    cell starts at 1."""
    state, errors = limb_run
    r = np.asarray(state.reliability)
    rigid = min(r[_cell(c)] for c in RIGID)
    assert rigid > r[_cell(BLUE)] + 0.1, (rigid, r[_cell(BLUE)])
    assert np.max(np.abs(errors)) < 4.0  # the box follows the target
    assert float(INIT(_frame(0), BOX, HW, config=RELIABLE,
                      params=vote.default_params()).reliability.min()) == 1.0


def test_reliable_votes_follow_the_rigid_part(limb_run):
    """On frame 18 (the limb 3 px right of its place on frame 17, whose R-tables the model
    holds), the votes weighed by the learned reliability peak at least as near the rigid part's
    center as unweighted votes, and votes weighed by 1 - reliability (the reversed rule) follow
    the limb (measured 0.41, 0.41 and 2.35 px from the center)."""
    state, _ = limb_run
    config, params = RELIABLE, vote.default_params()

    @jax.jit
    def peak_x(weighing):
        table = model.partition(state.target, state.background, config, params)
        rgb, inside = window.crop(_frame(18), state.box, HW, config)
        bins = model.descriptors(rgb, state.gray, config)
        maps = model.pixel_maps(table, state.codebook, bins, inside, config, params)
        r = reliability.of_pixels(weighing, bins, config)
        scores = voting.scores(maps, window.box_size(state.box, config), config, params,
                               reliability=r)
        center = hough.peak(scores).center[None]
        return box_geometry.points_to_image(center, window.image_box(state.box, config),
                                            out_hw=(config.window, config.window))[0, 0]

    true_x = 45 + 18 + 15 - 0.5  # the rigid part's center (0-based px)
    r = state.reliability
    weighed = abs(float(peak_x(r)) - true_x)
    plain = abs(float(peak_x(jnp.ones_like(r))) - true_x)
    reversed_ = abs(float(peak_x(1.0 - r)) - true_x)
    assert weighed <= plain <= reversed_, (weighed, plain, reversed_)
    assert reversed_ - weighed > 1.0, (weighed, plain, reversed_)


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
