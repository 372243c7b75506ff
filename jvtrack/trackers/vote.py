"""The unique feature vote tracker (dissertation chapter 5), as a pure init/step pair.

Every frame works on a search window ``window_ratio`` (2.8, 5.3.1) times the previous box per
axis, centered on the previous center and resampled to ``window x window`` px, so the target
box always spans ``B = window / window_ratio`` window px per axis and all window geometry is
static. The pieces, with the readings chosen where the text is open:

- Descriptors: HSV of each window pixel on a fine ``(16 * 2**depth)^3`` grid. The model keeps
  target and background descriptor counts per fine bin; the non-uniform cells (5.1, 5.2) are
  rebuilt from them every frame with :func:`jvtrack.kernels.cells.build_cells`. Target = inside
  the box, background = the rest of the window (inside the image).
- Spatial codebook (R-table): the displacement of each target descriptor from the target
  center, quantized to a ``codebook x codebook`` grid over the box (bounded size), with a count
  per entry. It is kept per level-0 cell (16^3, the cells before any split): finer cells share
  their parent's R-table, which bounds memory and the per-frame update to 16^3 x K counts.
- Center voting (5.3-5.6): a pixel of a unique cell (``d > theta_u``) votes for the center at
  its position minus each codebook entry, weighted by ``d`` times the entry's share of the
  R-table (the share, rather than one vote per entry as in 5.3, keeps big cells from
  dominating); Gaussian-weighted scores; arg max. The vote is trusted when its peak is at least
  ``theta_v`` of the reference peak (the model voting on its own frame, kept up to date with the
  learning factor); otherwise the center predicted by the motion model is used. Candidate
  centers for 5.9: within ``search_radius`` (6) px of it.
- Confidence map (5.8): ``d(C) * exp(-dist^2 / (2 sigma^2))`` for pixels of unique cells, with
  ``dist`` the distance of the pixel's displacement from the voted center to the nearest
  codebook entry of its cell (to the entry's rectangle, so 0 inside it); pixels of other cells
  get ``background_weight * d`` where ``d < 0``, so background colors count against a box.
- State (5.9): MAP over per-axis scales ``config.scales`` and centers around the voted center with
  :func:`jvtrack.kernels.scale_search.map_search`. ``p(Y | X) ~ C(X)`` is read as a Gibbs
  likelihood ``exp(C(X) / (temperature * C_1))`` of the surround contrast ``C(X)`` (mean
  confidence in the box less the mean in the equal-area ring around it): a box sum grows with
  the box wherever the map is positive, so it cannot tell the target's size, while the contrast
  has its maximum where the box fits the region of high confidence. That region may be only part
  of the target (a shirt, not the legs), so the contrast is taken of the box ``core`` times the
  candidate, with ``core`` (per axis) the best-contrast size / the box on the first frame
  (:func:`_core`), and ``C_1`` its first-frame contrast (the temperature is relative to how
  well the map separates this target). Prior: a zero-mean Gaussian on the per-frame change of
  center and scale whose spread is the RMS change over the last ``history`` (10) boxes (with a
  floor); a zero mean rather than a fitted one keeps a lost track from running away on its last
  velocity. Added to 5.9 (not in the text, which uses the votes only to place the search): the
  votes are a second observation of the center, ``p(votes | u) ~ (score(u) / score(peak)) **
  vote_weight`` (floored at 1e-3) when they are trusted, so a candidate away from the peak must
  gain more contrast than it loses votes; the text's own remark that the result "is not solely
  depending on the voting center but also the confidence map" (5.3, Figure 5.10) asks for both.
  With it the search may reach further (6 px of the window, 0.18 box sides, instead of 4)
  without the contrast pulling the box onto a distractor. Without the correlation filter
  (``appearance=False``, scale floor 0.02) the scale prior outweighs the contrast gain of a
  2.5 % step, so the box keeps its first size:
  looser settings shrink it on some targets, since with the first frame's model the contrast
  optimum on later frames lies inside the true size (the confidence fades first at the
  target's rim), a bias the motion prior cannot remove; what the contrast does improve is the
  choice among the candidate centers (measurements: docs/decisions.md).
- Chapter 5's scale observations (opt-in, off by default; issue 13). Two readings of 5.8-5.9
  that let the scale come from the model's geometry, each a second observation in the
  posterior as the votes are for the center: ``config.scale_votes`` adds the scale-space
  votes of implicit shape models, every unique pixel voting for the center at its R-table
  displacement times the candidate's per-axis scale (:func:`jvtrack.kernels.hough.scale_scores`
  at the voted center), as
  ``scale_vote_weight * log(score(s) / best)``; ``config.map_scales`` computes the confidence
  map (5.8) with the geometry (entries, sigma) at each of a few isotropic scales and scores each
  candidate on the map nearest its scale, so a grown target's rim is not counted against the
  larger boxes (5.9 scores a state X by the map of X, not of the previous size). Neither is
  biased inward: on a synthetic target that grows 2x and shrinks back either follows it with a
  looser prior (temperature 0.03, scale_floor 0.04). On the 19 shared sequences both, with that
  prior, cut the size error of the four strong-scale sequences to 0.54-0.64 of a frozen box's
  and raise their mean AUC (0.518 -> 0.550-0.564), but move the AUC of 8-10 other sequences up
  and 8-9 down (the box grows on Football1, Girl, Tiger1 and Lemming, where unique colors reach
  beyond the target; Crossing shrinks and Coke is lost), as with the looser prior alone (which
  leaves the four's size error at 0.96 of the frozen box's and shrinks David), so the defaults
  stay (measurements: docs/decisions.md, command ``python benchmarks/vote_scale.py``).
- Appearance (``config.appearance``, on by default; not in the dissertation, issue 13): a
  correlation filter (:mod:`jvtrack.kernels.correlation_filter`, MOSSE / DSST's linear filter
  on the window's gray level and gradient orientations) is a third observation in 5.9. The
  color votes place the target by colors alone and their model is nearly memoryless (the
  learning factor Lambda^2 is about 0.7 a frame), so a box that slides onto similarly colored
  background keeps voting for itself; the filter sees the target's structure and keeps a long
  memory (``filter_rate`` 0.025 a frame, DSST's; label sigma 0.1 of the box side, KCF's;
  regularization 0.01, DSST's, relative to the mean energy). It learns from the features within
  ``filter_support`` (2) times the box only, so that a textured background that stays put
  does not hold the box still while the target moves (CSRT's spatial reliability, in its
  simplest form), and not while lost. In 5.9 it adds ``filter_weight * log(r(u) / r_peak)``
  to each candidate center (as the votes do, floored at 1e-3; the response is on cells of
  ``filter_cell`` px, sampled bilinearly), candidate centers are searched around its peak too
  (every second px within ``search_radius``) as well as around the vote peak, and its peak
  response on windows of the box scaled by ``config.filter_scales`` (0.95, 1, 1.05;
  interpolated in log scale) observes the scale with ``filter_scale_weight`` (20), against a
  motion prior whose scale floor is 0.04 a frame. ``filter_weight`` 4 and
  ``filter_scale_weight`` 20 were chosen on the 19 shared sequences; halving or doubling
  either (2 and 6, 10 and 30) moves the mean OPE AUC by at most 0.03. The filter costs about
  1 ms a frame (on the six, 385 FPS against chapter 5's 469 in idle runs; measurements:
  docs/decisions.md, "Vote tracker: a correlation filter").
- Performance measure (5.10): Lambda = sum of ``min(n_old, n_new)`` over the old unique cells'
  target counts (pooled on a coarse ``lambda_grid^3`` grid) divided by ``sum n_old``: the
  "delta" of 5.10 as a histogram intersection, in [0, 1], low when the target is occluded.
- Update (5.11): counts and codebook blend with the learning factor ``Lambda ** learn_power``
  (the ``k`` of 5.11, 4.8); no update (and ``lost``) when Lambda < ``occlusion``.
- Anchor (opt-in, ``config.anchor`` > 0; issue 13): 5.10 compares the box with the model of
  the last frame, so a box that slides onto the background a little at a time keeps Lambda
  high while the model learns the background (Lemming: the box stays on the book behind the
  target from frame 18, Lambda about 0.9). Chapter 4 keeps a long-time model "to protect the
  tracker from drifting" (4.2); here the first frame's target counts on its unique cells' bins
  are kept as that model, and ``Lambda_0``, the same intersection of them with the new box's
  counts, caps Lambda:
  ``Lambda = min(Lambda, Lambda_0 ** anchor)`` for the update and the lost state alike. At 0
  (the default) Lambda is 5.10's and the step computes no Lambda_0.
- Re-detection (opt-in, ``config.redetect`` > 1; 4.2.5): while lost, the model votes over a
  window ``redetect`` times wider, and the box moves to a trusted peak where a box there is
  not lost by the step's own Lambda test (:func:`_redetect`). On the 19 shared sequences both
  together raise the OPE, TRE and SRE means but still lower some sequences in each (Biker in
  all three), which the rule of issue 13 does not keep, so both are off (measurements:
  docs/decisions.md, "Vote tracker: an anchor model and re-detection").
- Cell trust (5.7): a unique cell whose target count ratio old / new exceeds ``theta_h`` or falls
  below ``theta_l`` loses its target counts (it leaves the representation and is relearned).
- Track-ability (5.2.1 with 4.3): ``(S_t - S_b) / S_x`` with S_t / S_b the box / surround pixels
  of unique cells and S_x the box pixels, at initialization; verdict by 0.5 / 0.2 (4.4).
"""
from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.kernels import boxes, cells, correlation_filter, filters, hough, scale_search
from jvtrack.kernels.color_space import rgb_bin_index
from jvtrack.kernels.crops import crop_resize
from jvtrack.kernels.histogram import weighted_histogram
from jvtrack.kernels.materialize import materialize
from jvtrack.trackers import trackability as trackability_check
from jvtrack.trackers.driver import LOST, TRACKED, Tracker, params_from
from jvtrack.trackers.trackability import Trackability


@dataclasses.dataclass(frozen=True)
class VoteConfig:
    """Static configuration (shapes and code paths)."""

    window: int = 96  # side of the normalized search window, px
    window_ratio: float = 2.8  # window side / box side, per axis (5.3.1)
    base: int = 16  # first grid of the HSV space per axis (5.3.1)
    depth: int = 1  # maximum number of 2^3 splits of a cell
    codebook: int = 5  # R-table: codebook x codebook displacement entries per cell
    vote_radius: int = 5  # px, neighbourhood of the Gaussian vote weighting (5.5)
    search_radius: int = 6  # px, candidate centers within +-radius of the voted center
    # per-axis scales of the state search (5.3.1)
    scales: tuple[float, ...] = (0.9, 0.925, 0.95, 0.975, 1.0, 1.025, 1.05, 1.075, 1.1)
    history: int = 10  # frames in the motion model (5.3.1)
    lambda_grid: int = 4  # Lambda compares target counts pooled on a lambda_grid^3 HSV grid
    # scale likelihood: the ring reaches surround x the box per axis (equal area)
    surround: float = 2.0**0.5
    # per-axis box scales tried on the first frame (_core)
    core_scales: tuple[float, ...] = tuple(float(x) for x in np.geomspace(0.5, 1.5, 45))
    # isotropic scales of the confidence maps of 5.9 (None: one map at the previous size)
    map_scales: tuple[float, ...] | None = None
    # scale-space votes as an observation of the scale in 5.9 (weight: params.scale_vote_weight)
    scale_votes: bool = False
    # while lost, re-detect over a window this many times wider (1: no re-detection; _redetect)
    redetect: int = 1
    # Lambda is min(Lambda, Lambda_0 ** anchor), Lambda_0 that of the first frame's model (0: off)
    anchor: float = 0.0
    # a correlation filter on gradient orientations observes the center in 5.9, and candidate
    # centers are searched around its peak too (False: chapter 5's observations only)
    appearance: bool = True
    # isotropic window scales at which the filter's peak observes the scale (None: none; used
    # only with appearance)
    filter_scales: tuple[float, ...] | None = (0.95, 1.0, 1.05)
    filter_cell: int = 4  # the filter's feature cells, window px (HOG's and KCF's 4)

    def __post_init__(self):
        if (self.window < 16 or self.window_ratio <= 1 or self.codebook < 1 or self.history < 2
                or self.redetect < 1 or self.anchor < 0 or self.filter_cell < 1
                or self.window % self.filter_cell):
            raise ValueError(f"VoteConfig: invalid {self}")
        if self.map_scales is not None and (not self.map_scales or min(self.map_scales) <= 0):
            raise ValueError(f"VoteConfig: map_scales must be positive scales, got "
                             f"{self.map_scales}")
        if self.filter_scales is not None and (len(self.filter_scales) < 2
                                               or min(self.filter_scales) <= 0):
            raise ValueError(f"VoteConfig: filter_scales must be two or more positive scales, got "
                             f"{self.filter_scales}")

    @property
    def box_px(self) -> float:
        """Side of the target box in window px."""
        return self.window / self.window_ratio


class VoteParams(NamedTuple):
    """Numeric parameters (each a () float32 array; a leading axis sweeps them with vmap)."""

    theta_u: jax.Array  # uniqueness threshold of unique cells (5.2)
    theta_v: jax.Array  # center vote threshold, fraction of the reference peak
    theta_h: jax.Array  # cell trust: largest allowed old / new target count ratio (5.7)
    theta_l: jax.Array  # cell trust: smallest allowed ratio
    min_count: jax.Array  # N_t: a cell splits only with more descriptors than this
    vote_sigma: jax.Array  # Gaussian vote weighting sigma, fraction of the box side
    conf_sigma: jax.Array  # confidence map spatial sigma (5.8), fraction of the box side
    background_weight: jax.Array  # weight of the negative (non-unique) part of the confidence map
    # Gibbs likelihood exp(C / (temperature * C_1)) of the surround contrast (5.9)
    temperature: jax.Array
    # the votes' likelihood of a center in 5.9: (score / peak score) ** vote_weight
    vote_weight: jax.Array
    # the scale-space votes' likelihood of a scale pair in 5.9: (score / best) ** scale_vote_weight
    scale_vote_weight: jax.Array
    center_floor: jax.Array  # motion model: min center std per frame, fraction of the box side
    scale_floor: jax.Array  # motion model: min scale-change std per frame
    learn_power: jax.Array  # k: the learning factor is Lambda ** k (5.11)
    occlusion: jax.Array  # Lambda below this: occluded, lost, no update
    # the filter's likelihood of a center in 5.9: (response / peak) ** filter_weight
    filter_weight: jax.Array
    filter_rate: jax.Array  # the filter's learning rate per frame (not lost)
    filter_sigma: jax.Array  # the filter's Gaussian label sigma, fraction of the box side
    filter_lambda: jax.Array  # the filter's regularization, fraction of its mean energy
    # the filter learns from the features inside this multiple of the box (0: the whole window)
    filter_support: jax.Array
    # the filter's likelihood of a scale pair: (peak at sqrt(s_x s_y) / best) ** filter_scale_weight
    filter_scale_weight: jax.Array


def default_params(**overrides) -> VoteParams:
    """The default :class:`VoteParams`, with keyword overrides (floats).

    theta_u = 0.05 and theta_v = 0.2 are the dissertation's (5.3.1); it gives no values for the
    others: temperature, scale_floor, center_floor and vote_weight were chosen by sweeps on the
    shared sequences, the rest are round values the sweeps did not move (docs/decisions.md).
    """
    values = dict(
        theta_u=0.05, theta_v=0.2, theta_h=3.0, theta_l=1 / 3, min_count=8.0, vote_sigma=0.08,
        conf_sigma=0.1, background_weight=0.5, temperature=0.1, vote_weight=0.7,
        scale_vote_weight=0.0, center_floor=0.5, scale_floor=0.04, learn_power=2.0, occlusion=0.3,
        filter_weight=4.0, filter_rate=0.025, filter_sigma=0.1, filter_lambda=0.01,
        filter_scale_weight=20.0, filter_support=2.0,
    )
    return params_from(VoteParams, values, overrides)


# 5.3.1: window 2.8 x the box, 16^3 cells, scales 0.9..1.1, 10 frames of motion
PAPER = VoteConfig()
DEFAULT = PAPER


class VoteState(NamedTuple):
    """Tracker state (fixed shapes; F fine bins, C0 level-0 cells, K codebook entries)."""

    box: jax.Array  # (4,) float32 [x, y, w, h] image px
    target: jax.Array  # (F,) float32 target descriptor counts per fine bin
    background: jax.Array  # (F,) float32 background descriptor counts per fine bin
    codebook: jax.Array  # (C0, K) float32 R-table counts per level-0 cell and displacement entry
    vote_ref: jax.Array  # () float32 reference center vote peak
    core: jax.Array  # (2,) float32 size of the best-contrast box / the box, per axis (1st frame)
    contrast: jax.Array  # () float32 its surround contrast on the first frame
    history: jax.Array  # (L, 4) float32 [cx, cy, w, h] of the last L boxes, oldest first
    count: jax.Array  # () int32 valid rows of ``history``
    trackability: jax.Array  # () float32 track-ability score at initialization
    lost: jax.Array  # () bool the target was occluded / lost in the last frame
    anchor: jax.Array  # (F,) float32 the first frame's target counts on its unique cells' bins
    # (C, n, n // 2 + 1) filter on n = N / filter_cell cells (C = 0 without it)
    appearance: correlation_filter.Filter


class VoteOutput(NamedTuple):
    """Per-frame output."""

    box: jax.Array  # (4,) float32 [x, y, w, h] image px
    score: jax.Array  # () float32 performance measure Lambda in [0, 1]
    lost: jax.Array  # () bool occluded / lost: no model update
    status: jax.Array  # () int32 driver.TRACKED, or driver.LOST when ``lost``
    vote: jax.Array  # () float32 center vote peak / reference peak
    trackability: jax.Array  # () float32 track-ability score of the first frame


# ---------------------------------------------------------------------------------------------
# static window geometry


def _entry_centers(config: VoteConfig) -> np.ndarray:
    """(K, 2) float (dx, dy) centers of the R-table entries, window px at the box size B."""
    s, b = config.codebook, config.box_px
    c = (np.arange(s) + 0.5) * b / s - b / 2
    dx, dy = np.meshgrid(c, c, indexing="xy")
    return np.stack([dx.reshape(-1), dy.reshape(-1)], axis=1).astype(np.float32)


def _vote_offsets(config: VoteConfig) -> tuple[tuple[int, int], ...]:
    return tuple((int(round(dx)), int(round(dy))) for dx, dy in _entry_centers(config))


def _search_shifts(config: VoteConfig, step: int = 1) -> np.ndarray:
    r = np.arange(-config.search_radius, config.search_radius + 1, step, dtype=np.float32)
    gx, gy = np.meshgrid(r, r, indexing="xy")
    return np.stack([gx.reshape(-1), gy.reshape(-1)], axis=1)


def _window_center(config: VoteConfig) -> jax.Array:
    return jnp.full((2,), (config.window - 1) / 2.0, jnp.float32)


def _window_box(box, config: VoteConfig):
    """(4,) window [x, y, w, h] in image px: window_ratio x the box, same center."""
    return boxes.scale(box, config.window_ratio)


# ---------------------------------------------------------------------------------------------
# per-window pieces


def _window_crop(frame, box, image_hw, config: VoteConfig):
    """(3, N, N) float32 RGB window around ``box`` (resampled to N = ``config.window`` px) and
    its (N, N) bool in-image mask."""
    return crop_resize(frame, _window_box(box, config), out_hw=(config.window, config.window),
                       image_hw=image_hw, channels_first=True)


def _observe(frame, box, image_hw, config: VoteConfig):
    """Fine HSV bin (N, N) int32, in-image mask (N, N) bool and the filter's features (C, n, n)
    float32 on n = N / ``filter_cell`` cells (C = 0 without ``config.appearance``) of the window
    around ``box``."""
    crop, inside = _window_crop(frame, box, image_hw, config)
    g = cells.fine_levels(base=config.base, depth=config.depth)
    n = config.window // config.filter_cell
    feats = (correlation_filter.features(crop, cell=config.filter_cell) if config.appearance
             else jnp.zeros((0, n, n), jnp.float32))
    # read by several gathers and scatters: computed once (jvtrack.kernels.materialize)
    bins = materialize(lambda rgb: rgb_bin_index(rgb, bins=(g, g, g), channel_axis=0), crop)
    return bins, inside, feats


def _filter_scale_log_likelihood(state: VoteState, frame, image_hw, peak, config: VoteConfig,
                                 params: VoteParams):
    """(S, S) ``filter_scale_weight * log(p(sqrt(s_x s_y)) / max p)`` for the scale pairs of
    ``config.scales``: ``p(g)`` the peak of the filter's response to the window of the box
    scaled by ``g`` (each of ``config.filter_scales``; resampled to the same window px, so a
    target grown by ``g`` looks as the filter learned it), interpolated linearly in ``log g``
    (clamped at the ends); peaks floored at ``_VOTE_FLOOR`` of the best. ``peak`` () is the
    peak at scale 1 (the step's own window)."""
    peaks = []
    for g in config.filter_scales:
        if g == 1.0:
            peaks.append(peak)
        else:
            crop, _ = _window_crop(frame, boxes.scale(state.box, g), image_hw, config)
            f = correlation_filter.features(crop, cell=config.filter_cell)
            peaks.append(jnp.max(correlation_filter.response(
                state.appearance, f, regularization=params.filter_lambda)))
    peaks = jnp.stack(peaks)
    log_p = jnp.log(jnp.maximum(peaks / jnp.maximum(jnp.max(peaks), 1e-9), _VOTE_FLOOR))
    s = np.log(np.asarray(config.scales, np.float32))
    iso = jnp.asarray(0.5 * (s[:, None] + s[None, :]))
    order = np.argsort(config.filter_scales)
    at = jnp.interp(iso, jnp.asarray(np.log(np.asarray(config.filter_scales, np.float32))[order]),
                    log_p[order])
    return params.filter_scale_weight * at


def _train_filter(feats, inside, center, size, config: VoteConfig, params: VoteParams):
    """The filter of one window's (C, n, n) features, its label peaked at the window-px
    ``center``; it learns from the features of the cells within ``filter_support`` times the
    box ``size`` (window px) around it, weighted by their share of in-image pixels."""
    cell, n = config.filter_cell, config.window // config.filter_cell
    sigma = params.filter_sigma * config.box_px / cell
    label = filters.gaussian_window(n, n, sigma_y=sigma, sigma_x=sigma,
                                    center=correlation_filter.to_cells(center, cell=cell))
    support = jnp.where(params.filter_support > 0,
                        _box_mask(center, size * params.filter_support, config), True) & inside
    share = support.astype(jnp.float32).reshape(n, cell, n, cell).mean(axis=(1, 3))
    return correlation_filter.train(feats * share, label)


def _box_mask(center, size, config: VoteConfig):
    """(N, N) bool: window pixels of the box of ``center`` and ``size`` (window px)."""
    return boxes.mask(boxes.from_center(center, size), shape=(config.window, config.window))


def _learn(bins, inside, center, size, config: VoteConfig):
    """Counts of a labelled window: fine target / background (F,) and R-table (C0, K)."""
    f = cells.fine_levels(base=config.base, depth=config.depth) ** 3
    in_box = _box_mask(center, size, config) & inside
    target = weighted_histogram(bins, in_box.astype(jnp.float32), num_bins=f)
    background = weighted_histogram(bins, (inside & ~in_box).astype(jnp.float32), num_bins=f)
    s = config.codebook
    p = jnp.arange(config.window, dtype=jnp.float32)
    kx = jnp.clip(jnp.floor((p - center[0]) / size[0] * s + s / 2.0), 0, s - 1).astype(jnp.int32)
    ky = jnp.clip(jnp.floor((p - center[1]) / size[1] * s + s / 2.0), 0, s - 1).astype(jnp.int32)
    entry = ky[:, None] * s + kx[None, :]
    level0 = jnp.asarray(cells.fine_to_level(base=config.base, depth=config.depth, level=0))[bins]
    codebook = weighted_histogram(level0 * s * s + entry, in_box.astype(jnp.float32),
                                  num_bins=config.base**3 * s * s).reshape(config.base**3, s * s)
    return target, background, codebook


class _Maps(NamedTuple):
    uniqueness: jax.Array  # (N, N) d of each pixel's cell
    unique: jax.Array  # (N, N) bool
    entries: jax.Array  # (N, N, K) R-table counts of each pixel's level-0 cell
    table: cells.CellTable


def _table(state: VoteState, config: VoteConfig, params: VoteParams) -> cells.CellTable:
    """The non-uniform cells (5.1, 5.2) of the model's counts."""
    return cells.build_cells(state.target, state.background, base=config.base, depth=config.depth,
                             theta_u=params.theta_u, min_count=params.min_count)


def _maps(state: VoteState, bins, inside, config: VoteConfig, params: VoteParams,
          table: cells.CellTable | None = None) -> _Maps:
    table = _table(state, config, params) if table is None else table
    d = cells.bin_uniqueness(table)[bins]
    level0 = jnp.asarray(cells.fine_to_level(base=config.base, depth=config.depth, level=0))[bins]
    return _Maps(uniqueness=d, unique=(d > params.theta_u) & inside,
                 entries=state.codebook[level0], table=table)


# vote likelihood: a candidate with almost no votes costs log(1e-3) ~ -7, not -inf
_VOTE_FLOOR = 1e-3


def _vote_weights(maps: _Maps):
    """(N, N, K) float32 vote weight of each pixel for each R-table entry: ``d`` of its unique
    cell times the entry's share of the cell's R-table."""
    share = maps.entries / jnp.maximum(jnp.sum(maps.entries, axis=-1, keepdims=True), 1e-6)
    return jnp.where(maps.unique, maps.uniqueness, 0.0)[..., None] * share


def _vote_scores(weights, config: VoteConfig, params: VoteParams):
    """(N, N) float32 Gaussian-weighted center vote scores (5.3-5.6) of the (N, N, K) weights."""
    votes = hough.vote_map(weights, offsets=_vote_offsets(config))
    return hough.gaussian_scores(votes, sigma=params.vote_sigma * config.box_px,
                                 radius=config.vote_radius)


def _scale_log_likelihood(weights, center, config: VoteConfig, params: VoteParams):
    """(S, S) ``scale_vote_weight * log(score(s_x, s_y) / best)`` of the scale-space votes for the
    window-px ``center`` (:func:`jvtrack.kernels.hough.scale_scores`), floored at
    ``_VOTE_FLOOR``, for the scale pairs of ``config.scales``."""
    scores = hough.scale_scores(weights, center, offsets=_entry_centers(config),
                                scales=config.scales, sigma=params.vote_sigma * config.box_px)
    ratio = scores / jnp.maximum(jnp.max(scores), 1e-9)
    return params.scale_vote_weight * jnp.log(jnp.maximum(ratio, _VOTE_FLOOR))


def _vote_log_likelihood(scores, peak: hough.VotePeak, centers, params: VoteParams):
    """(M,) ``vote_weight * log(score(u) / score(peak))`` of the candidate centers (M, 2) (x, y) px
    of the (H, W) ``scores``, at the nearest pixel clipped to the map; the ratio floored at
    ``_VOTE_FLOOR``."""
    h, w = scores.shape
    at = jnp.clip(jnp.round(centers).astype(jnp.int32), 0, jnp.asarray([w - 1, h - 1]))
    ratio = scores[at[:, 1], at[:, 0]] / jnp.maximum(peak.score, 1e-9)
    return params.vote_weight * jnp.log(jnp.maximum(ratio, _VOTE_FLOOR))


def _confidence_parts(maps: _Maps, inside, center, config: VoteConfig, params: VoteParams,
                      scale: float = 1.0):
    """The two parts of the confidence map (5.8) around the window-px ``center``.

    Returns (N, N) float32 ``(positive, negative)``: ``d * exp(-dist^2 / (2 sigma^2))`` on pixels
    of unique cells, and ``max(-d, 0)`` on the others; the map is ``positive - background_weight *
    negative``. ``scale`` (static) scales the model's geometry (R-table entries and sigma) for a
    target of ``scale`` times the previous size.
    """
    p = jnp.arange(config.window, dtype=jnp.float32)
    half = scale * config.box_px / (2 * config.codebook)
    entry = jnp.asarray(scale * _entry_centers(config))
    dx = jnp.maximum(jnp.abs((p - center[0])[:, None] - entry[None, :, 0]) - half, 0.0)  # (N, K)
    dy = jnp.maximum(jnp.abs((p - center[1])[:, None] - entry[None, :, 1]) - half, 0.0)
    dist2 = dy[:, None, :] ** 2 + dx[None, :, :] ** 2  # (N, N, K)
    present = maps.entries >= 0.5
    nearest = jnp.min(jnp.where(present, dist2, jnp.inf), axis=-1)
    sigma = params.conf_sigma * config.box_px * scale
    positive = jnp.where(maps.unique, maps.uniqueness * jnp.exp(-nearest / (2.0 * sigma**2)), 0.0)
    negative = jnp.where(maps.unique | ~inside, 0.0, jnp.maximum(-maps.uniqueness, 0.0))
    return positive, negative


def _core(confidence, inside, config: VoteConfig):
    """(2,) per-axis size of the best-contrast box / the first box, and its contrast ().

    The surround contrast (:func:`jvtrack.kernels.scale_search.surround_contrast`) of boxes
    ``config.core_scales`` x the first box per axis around its center, on the first frame: the
    unique colors may cover only part of the target (a shirt, not the legs), and the target box
    keeps this ratio to the box that fits them.
    """
    f = np.asarray(config.core_scales, np.float32)
    fx, fy = np.meshgrid(f, f, indexing="ij")
    pairs = jnp.asarray(np.stack([fx.reshape(-1), fy.reshape(-1)], axis=1))
    scores = scale_search.surround_contrast(confidence, scale_search.valid_rectangle(inside),
                                            _window_center(config)[None], pairs * config.box_px,
                                            surround=config.surround)[0]
    best = jnp.argmax(scores)
    return pairs[best], scores[best]


def _intersection(reference, new, mask, config: VoteConfig):
    """Pooled intersection of (F,) target counts on the fine bins of ``mask`` (F,) bool: the
    counts are pooled onto the coarse ``lambda_grid^3`` grid (per-cell counts of a few
    descriptors are too noisy to compare one by one), and the sum of the bins' minima is divided
    by the reference's total: in [0, 1], 0 when the reference holds nothing."""
    g, q = cells.fine_levels(base=config.base, depth=config.depth), config.lambda_grid
    pool = lambda x: jnp.where(mask, x, 0.0).reshape(q, g // q, q, g // q, q, g // q).sum(
        axis=(1, 3, 5))
    old_c, new_c = pool(reference), pool(new)
    total = jnp.sum(old_c)
    lam = jnp.where(total > 0, jnp.sum(jnp.minimum(old_c, new_c)) / jnp.maximum(total, 1e-6), 0.0)
    return jnp.clip(lam, 0.0, 1.0)


def _unique_cells(table: cells.CellTable, params: VoteParams):
    """(C,) bool: the partition's unique cells (5.2), uniqueness above ``theta_u``."""
    return table.leaf & (table.uniqueness > params.theta_u)


def _lambda(table: cells.CellTable, state: VoteState, target_new, config: VoteConfig,
            params: VoteParams):
    """Lambda (5.10) of new (F,) target counts against the model's, ``table`` its partition.

    The :func:`_intersection` of the old and new counts over the old unique cells: 1 when the
    new box holds the same unique descriptors, low under occlusion or drift. With
    ``config.anchor`` it is capped by the first frame's model: ``min(Lambda, Lambda_0 **
    anchor)``.
    """
    unique_old = _unique_cells(table, params)
    lam = _intersection(state.target, target_new, unique_old[table.cell_of_bin], config)
    if config.anchor:
        lam0 = _intersection(state.anchor, target_new, state.anchor > 0, config)
        lam = jnp.minimum(lam, lam0**config.anchor)
    return lam


def _untrusted(table: cells.CellTable, target_new, config: VoteConfig, params: VoteParams):
    """(C,) bool untrusted slots (5.7) of the old partition given new (F,) target counts."""
    t_new = cells.pool_levels(target_new, base=config.base, depth=config.depth)
    unique_old = _unique_cells(table, params)
    ratio = (table.target + 1.0) / (t_new + 1.0)
    return unique_old & ((ratio > params.theta_h) | (ratio < params.theta_l))


def _trackability_score(table: cells.CellTable, bins, inside, config: VoteConfig,
                        params: VoteParams):
    unique = cells.bin_uniqueness(table)[bins] > params.theta_u
    in_box = _box_mask(_window_center(config), jnp.full((2,), config.box_px, jnp.float32), config)
    return trackability_check.score(unique & inside, in_box, inside)


# ---------------------------------------------------------------------------------------------
# init / step


def init(frame, box, image_hw, *, config: VoteConfig, params: VoteParams,
         weights=None) -> VoteState:
    """Learn the representation from the first frame.

    Args:
      frame: (H, W, 3) uint8 RGB (may be zero-padded beyond ``image_hw``).
      box: (4,) float32 ``[x, y, w, h]`` 0-based image px.
      image_hw: (2,) int32 real ``[height, width]``.
      config: :class:`VoteConfig` (static).
      params: :class:`VoteParams` (:func:`default_params`).
      weights: ignored (the vote tracker has no weights; the protocol's argument).
    Returns:
      :class:`VoteState`.
    """
    del weights
    box = jnp.asarray(box, jnp.float32)
    bins, inside, feats = _observe(frame, box, image_hw, config)
    size = jnp.full((2,), config.box_px, jnp.float32)
    target, background, codebook = _learn(bins, inside, _window_center(config), size, config)
    state = VoteState(
        box=box,
        target=target,
        background=background,
        codebook=codebook,
        vote_ref=jnp.float32(1.0),
        core=jnp.ones((2,), jnp.float32),
        contrast=jnp.float32(1.0),
        history=jnp.tile(jnp.concatenate([boxes.center(box), box[2:]])[None], (config.history, 1)),
        count=jnp.int32(1),
        trackability=jnp.float32(0.0),
        lost=jnp.bool_(False),
        anchor=target,
        appearance=_train_filter(feats, inside, _window_center(config), size, config, params),
    )
    maps = _maps(state, bins, inside, config, params)
    ref = hough.peak(_vote_scores(_vote_weights(maps), config, params)).score
    positive, negative = _confidence_parts(maps, inside, _window_center(config), config, params)
    core, contrast = _core(positive - params.background_weight * negative, inside, config)
    unique = _unique_cells(maps.table, params)[maps.table.cell_of_bin]
    return state._replace(
        anchor=jnp.where(unique, target, 0.0),
        vote_ref=jnp.maximum(ref, 1e-6), core=core, contrast=jnp.maximum(contrast, 1e-3),
        trackability=_trackability_score(maps.table, bins, inside, config, params))


@functools.partial(jax.jit, static_argnames="config")
def trackability(frame, box, image_hw, *, config: VoteConfig, params: VoteParams,
                 weights=None) -> Trackability:
    """Track-ability check of a first frame (5.2.1, 4.3, 4.4).

    Args: as :func:`init`.
    Returns:
      :class:`Trackability`: score ``(S_t - S_b) / S_x`` and verdict (``VERDICTS[verdict]``:
      > 0.5 trackable, > 0.2 may be tracked, otherwise cannot be tracked).
    """
    score = init(frame, box, image_hw, config=config, params=params, weights=weights).trackability
    return trackability_check.from_score(score)


def _redetect(state: VoteState, table: cells.CellTable, frame, image_hw, config: VoteConfig,
              params: VoteParams) -> VoteState:
    """Re-detection while lost (4.2.5, read for the vote tracker): the model, not updated while
    lost, votes (5.3-5.6) over a window ``config.redetect`` times wider than the search window
    (the same window px per box side, so the R-table applies as it is). Where the peak is
    trusted (at least ``theta_v`` of the reference peak) and the box there, at the current size,
    is not lost by the step's own rule (its :func:`_lambda` at least ``occlusion``: a similar
    object's votes alone do not move the box), the box moves there, keeping its size, and the
    motion history restarts at it (a jump is not a velocity); otherwise the state is returned
    as it is. The text searches the whole image; a window of bounded size keeps the
    shapes static."""
    wide = dataclasses.replace(config, window=config.window * config.redetect,
                               window_ratio=config.window_ratio * config.redetect)
    bins, inside, _ = _observe(frame, state.box, image_hw, dataclasses.replace(wide,
                                                                                appearance=False))
    peak = hough.peak(_vote_scores(_vote_weights(_maps(state, bins, inside, wide, params, table)),
                                   wide, params))
    size = jnp.full((2,), wide.box_px, jnp.float32)
    target_new = _learn(bins, inside, peak.center, size, wide)[0]
    found = ((peak.score >= params.theta_v * state.vote_ref)
             & (_lambda(table, state, target_new, config, params) >= params.occlusion))
    center = boxes.points_to_image(peak.center[None], _window_box(state.box, wide),
                                   out_hw=(wide.window, wide.window))[0]
    box = jnp.where(found, boxes.from_center(center, state.box[2:]), state.box)
    history = jnp.where(found, jnp.concatenate([center, state.box[2:]])[None], state.history)
    return state._replace(box=box, history=history, count=jnp.where(found, 1, state.count))


def step(state: VoteState, frame, image_hw, *, config: VoteConfig, params: VoteParams,
         weights=None):
    """Track one frame.

    Args:
      state: :class:`VoteState` from :func:`init` or the previous step.
      frame: (H, W, 3) uint8 RGB (may be zero-padded beyond ``image_hw``).
      image_hw: (2,) int32 real ``[height, width]``.
      config, params, weights: as :func:`init`.
    Returns:
      ``(state, VoteOutput)``.
    """
    del weights
    n = config.window
    table = _table(state, config, params)
    if config.redetect > 1:
        state = jax.lax.cond(state.lost, lambda s: _redetect(s, table, frame, image_hw, config,
                                                                params), lambda s: s, state)
    bins, inside, feats = _observe(frame, state.box, image_hw, config)
    maps = _maps(state, bins, inside, config, params, table)
    # motion model, in window px (x and y scale differently: the window is resampled per axis)
    floor = jnp.concatenate([params.center_floor * state.box[2:],
                             jnp.full((2,), params.scale_floor)])
    motion = scale_search.motion_model(state.history, state.count, floor=floor, zero_mean=True)
    px = n / (config.window_ratio * state.box[2:])  # window px per image px, (x, y)
    unit = jnp.concatenate([px, jnp.ones((2,), jnp.float32)])
    motion = scale_search.Motion(mean=motion.mean * unit, std=motion.std * unit)
    center0 = _window_center(config)
    predicted = center0 + motion.mean[:2]
    # center voting (5.3-5.6) with the vote threshold theta_v
    weights = _vote_weights(maps)
    scores = _vote_scores(weights, config, params)
    peak = hough.peak(scores)
    vote = peak.score / state.vote_ref
    trusted = vote >= params.theta_v
    voted = jnp.where(trusted, peak.center, predicted)
    centers = voted + jnp.asarray(_search_shifts(config))
    if config.appearance:  # the filter's response, and candidates around its peak too
        filter_scores = correlation_filter.response(state.appearance, feats,
                                                    regularization=params.filter_lambda)
        filter_peak = hough.peak(filter_scores)
        filter_center = config.filter_cell * filter_peak.center + (config.filter_cell - 1) / 2
        centers = jnp.concatenate([centers,
                                   filter_center + jnp.asarray(_search_shifts(config, 2))])
    # the votes as a second observation of the center in 5.9 (none when they are not trusted)
    vote_ll = jnp.where(trusted, _vote_log_likelihood(scores, peak, centers, params), 0.0)
    if config.appearance:
        at = correlation_filter.sample(
            filter_scores, correlation_filter.to_cells(centers, cell=config.filter_cell))
        ratio = at / jnp.maximum(filter_peak.score, 1e-9)
        vote_ll = vote_ll + params.filter_weight * jnp.log(jnp.maximum(ratio, _VOTE_FLOOR))
    scale_ll = None
    if config.scale_votes:
        scale_ll = jnp.where(trusted, _scale_log_likelihood(weights, peak.center, config, params),
                             0.0)
    if config.appearance and config.filter_scales:
        filter_ll = _filter_scale_log_likelihood(state, frame, image_hw, filter_peak.score, config,
                                                 params)
        scale_ll = filter_ll if scale_ll is None else scale_ll + filter_ll
    # confidence map (5.8) and MAP state (5.9)
    confidence = [positive - params.background_weight * negative for positive, negative in (
        _confidence_parts(maps, inside, voted, config, params, scale=g)
        for g in (config.map_scales or (1.0,)))]
    found = scale_search.map_search(
        jnp.stack(confidence) if config.map_scales else confidence[0],
        valid=scale_search.valid_rectangle(inside), map_scales=config.map_scales,
        prev_center=center0,
        prev_size=jnp.full((2,), config.box_px, jnp.float32), centers=centers,
        scales=config.scales, motion=motion, temperature=params.temperature * state.contrast,
        core=state.core, surround=config.surround, center_log_likelihood=vote_ll,
        scale_log_likelihood=scale_ll)
    # performance measure (5.10) and update (5.11) with cell trust (5.7)
    target_new, background_new, codebook_new = _learn(bins, inside, found.center, found.size,
                                                      config)
    lam = _lambda(maps.table, state, target_new, config, params)
    untrusted = _untrusted(maps.table, target_new, config, params)
    lost = lam < params.occlusion
    rate = jnp.where(lost, 0.0, lam**params.learn_power)
    drop = jnp.where(lost, False, untrusted)[maps.table.cell_of_bin]
    blend = lambda old, new: (1.0 - rate) * old + rate * new
    appearance = state.appearance
    if config.appearance:
        appearance = correlation_filter.blend(
            appearance, _train_filter(feats, inside, found.center, found.size, config, params),
            jnp.where(lost, 0.0, params.filter_rate))
    # image box: the scale is kept while lost (an occluder says nothing about the target size)
    scale = jnp.where(lost, 1.0, found.scale)
    wbox = _window_box(state.box, config)
    center_img = boxes.points_to_image(found.center[None], wbox, out_hw=(n, n))[0]
    size_img = state.box[2:] * scale
    box = boxes.from_center(center_img, size_img)
    history = jnp.concatenate([state.history[1:], jnp.concatenate([center_img, size_img])[None]])
    new_state = VoteState(
        box=box,
        target=jnp.where(drop, 0.0, blend(state.target, target_new)),
        background=blend(state.background, background_new),
        codebook=blend(state.codebook, codebook_new),
        vote_ref=blend(state.vote_ref, jnp.maximum(peak.score, 1e-6)),
        core=state.core,
        contrast=state.contrast,
        history=history,
        count=jnp.minimum(state.count + 1, config.history),
        trackability=state.trackability,
        lost=lost,
        anchor=state.anchor,
        appearance=appearance,
    )
    status = jnp.where(lost, LOST, TRACKED).astype(jnp.int32)
    return new_state, VoteOutput(box=box, score=lam, lost=lost, status=status, vote=vote,
                                 trackability=state.trackability)


TRACKER = Tracker(name="vote", init=init, step=step, default_config=DEFAULT,
                  default_params=default_params, trackability=trackability, load_weights=None)

__all__ = [
    "DEFAULT",
    "PAPER",
    "TRACKER",
    "VoteConfig",
    "VoteOutput",
    "VoteParams",
    "VoteState",
    "default_params",
    "init",
    "step",
    "trackability",
]
