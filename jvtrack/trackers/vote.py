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
- State (5.9): MAP over per-axis scales ``cfg.scales`` and centers around the voted center with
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
  without the contrast pulling the box onto a distractor. Measured limits: with the default
  temperature the scale prior outweighs the contrast gain of a 2.5 % step, so the box keeps its
  first size, as with the box sum it replaces; a looser setting lets the box follow vot15_bag
  and Biker (AUC 0.54 -> 0.71 and 0.26 -> 0.40 at temperature 0.01, scale_floor 0.04) but
  shrinks it on Girl and Couple to a fraction of the target (0.48 -> 0.15, 0.59 -> 0.29): with
  the model of the first frame, the contrast optimum on later frames of Girl, Couple and
  Crossing is 10-25 % smaller than the true size (the confidence fades first at the target's
  rim as the appearance changes), a bias the motion prior cannot remove. What the contrast
  does improve is the choice among the candidate centers.
- Performance measure (5.10): Lambda = sum of ``min(n_old, n_new)`` over the old unique cells'
  target counts (pooled on a coarse ``lambda_grid^3`` grid) divided by ``sum n_old``: the
  "delta" of 5.10 as a histogram intersection, in [0, 1], low when the target is occluded.
- Update (5.11): counts and codebook blend with the learning factor ``Lambda ** learn_power``
  (the ``k`` of 5.11, 4.8); no update (and ``lost``) when Lambda < ``occlusion``.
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

from jvtrack.kernels import cells, hough, scale_search
from jvtrack.kernels.color import rgb_bin_index
from jvtrack.kernels.crops import crop_resize, rect_mask, window_to_image
from jvtrack.kernels.histogram import weighted_histogram
from jvtrack.kernels.materialize import materialize
from jvtrack.trackers.driver import Tracker
from jvtrack.trackers.trackability import (CANNOT_BE_TRACKED, MAY_BE_TRACKED, TRACKABLE, VERDICTS,
                                           Trackability, from_score)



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
    scales: tuple[float, ...] = (0.9, 0.925, 0.95, 0.975, 1.0, 1.025, 1.05, 1.075, 1.1)  # per axis (5.3.1)
    history: int = 10  # frames in the motion model (5.3.1)
    lambda_grid: int = 4  # Lambda compares target counts pooled on a lambda_grid^3 HSV grid
    surround: float = 2.0**0.5  # scale likelihood: ring out to surround x the box per axis (equal area)
    core_scales: tuple[float, ...] = tuple(float(x) for x in np.geomspace(0.5, 1.5, 45))  # 1st frame

    def __post_init__(self):
        if self.window < 16 or self.window_ratio <= 1 or self.codebook < 1 or self.history < 2:
            raise ValueError(f"VoteConfig: invalid {self}")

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
    temperature: jax.Array  # Gibbs likelihood exp(C / (temperature * C_1)) of the surround contrast (5.9)
    vote_weight: jax.Array  # the votes' likelihood of a center in 5.9: (score / peak score) ** vote_weight
    center_floor: jax.Array  # motion model: min center std per frame, fraction of the box side
    scale_floor: jax.Array  # motion model: min scale-change std per frame
    learn_power: jax.Array  # k: the learning factor is Lambda ** k (5.11)
    occlusion: jax.Array  # Lambda below this: occluded, lost, no update


def default_params(**overrides) -> VoteParams:
    """The default :class:`VoteParams`, with keyword overrides (floats).

    theta_u = 0.05 and theta_v = 0.2 are the dissertation's (5.3.1); it gives no values for the
    others. theta_h / theta_l (3, 1/3), min_count (8 descriptors), vote_sigma / conf_sigma (0.08 /
    0.1 box sides), background_weight (0.5), learn_power (2) and occlusion (0.3) are round
    values that the sweeps on the shared sequences did not move (background_weight 0.25..1 x
    conf_sigma 0.1, 0.2 re-checked with the contrast likelihood; learn_power 5..20, a slower
    update, loses Crossing, Couple or Football1). temperature (0.1, in units of the first-frame
    contrast) and scale_floor (0.02) are measured: a sweep of temperature 0.01..0.2 x
    scale_floor 0.01..0.05 on the six shared sequences, each also started at a third of its
    length; every setting loose enough to change the box size lost more on Girl / Couple than
    it gained on vot15_bag (see the module docstring). center_floor 0.5 (of 0.2, 0.3, 0.5 box
    sides per frame): a tight motion prior makes the box lag a fast target. vote_weight 0.7 (of
    0, 0.5, 0.7, 1, 1.5) with the 6 px search: the twelve runs above, each started from the true
    first box and from two boxes shifted (in another check: rescaled) by 3 %, mean AUC 0.494
    (0.499) against 0.485 (0.493) with no vote term and a 4 px search, 0.480 (0.488) with
    weight 1; a gain within the tracker's run-to-run spread except on Football1 (0.67 -> 0.72).
    """
    values = dict(
        theta_u=0.05, theta_v=0.2, theta_h=3.0, theta_l=1 / 3, min_count=8.0, vote_sigma=0.08,
        conf_sigma=0.1, background_weight=0.5, temperature=0.1, vote_weight=0.7, center_floor=0.5,
        scale_floor=0.02, learn_power=2.0, occlusion=0.3,
    )
    unknown = set(overrides) - set(values)
    if unknown:
        raise ValueError(f"unknown VoteParams fields: {sorted(unknown)}")
    values.update(overrides)
    return VoteParams(**{k: jnp.asarray(v, jnp.float32) for k, v in values.items()})


PAPER = VoteConfig()  # 5.3.1: window 2.8 x the box, 16^3 cells, scales 0.9..1.1, 10 frames of motion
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


class VoteOutput(NamedTuple):
    """Per-frame output."""

    box: jax.Array  # (4,) float32 [x, y, w, h] image px
    score: jax.Array  # () float32 performance measure Lambda in [0, 1]
    lost: jax.Array  # () bool occluded / lost: no model update
    vote: jax.Array  # () float32 center vote peak / reference peak
    trackability: jax.Array  # () float32 track-ability score of the first frame


# ---------------------------------------------------------------------------------------------
# static window geometry


def _entry_centers(cfg: VoteConfig) -> np.ndarray:
    """(K, 2) float (dx, dy) centers of the R-table entries, window px at the box size B."""
    s, b = cfg.codebook, cfg.box_px
    c = (np.arange(s) + 0.5) * b / s - b / 2
    dx, dy = np.meshgrid(c, c, indexing="xy")
    return np.stack([dx.reshape(-1), dy.reshape(-1)], axis=1).astype(np.float32)


def _vote_offsets(cfg: VoteConfig) -> tuple[tuple[int, int], ...]:
    return tuple((int(round(dx)), int(round(dy))) for dx, dy in _entry_centers(cfg))


def _search_shifts(cfg: VoteConfig) -> np.ndarray:
    r = np.arange(-cfg.search_radius, cfg.search_radius + 1, dtype=np.float32)
    gx, gy = np.meshgrid(r, r, indexing="xy")
    return np.stack([gx.reshape(-1), gy.reshape(-1)], axis=1)


def _window_center(cfg: VoteConfig) -> jax.Array:
    return jnp.full((2,), (cfg.window - 1) / 2.0, jnp.float32)


def _window_box(box, cfg: VoteConfig):
    """(4,) window [x, y, w, h] in image px: window_ratio x the box, same center."""
    size = box[2:] * cfg.window_ratio
    center = box[:2] + box[2:] / 2.0
    return jnp.concatenate([center - size / 2.0, size])


def _center_box(center, size):
    """(4,) [x, y, w, h] of a box with pixel-coordinate ``center`` (as window_to_image maps)."""
    return jnp.concatenate([center - size / 2.0 + 0.5, size])


# ---------------------------------------------------------------------------------------------
# per-window pieces


def _observe(frame, box, image_hw, cfg: VoteConfig):
    """Fine HSV bin (N, N) int32 and in-image mask (N, N) bool of the window around ``box``."""
    crop, inside = crop_resize(frame, _window_box(box, cfg), out_hw=(cfg.window, cfg.window), image_hw=image_hw,
                               channels_first=True)
    g = cells.fine_levels(base=cfg.base, depth=cfg.depth)
    # read by several gathers and scatters: computed once (jvtrack.kernels.materialize)
    return materialize(lambda rgb: rgb_bin_index(rgb, bins=(g, g, g), channel_axis=0), crop), inside


def _box_mask(center, size, cfg: VoteConfig):
    """(N, N) bool: window pixels whose centers lie in the box (see scale_search)."""
    lo, hi = center - size / 2.0, center + size / 2.0
    return rect_mask(jnp.concatenate([lo, hi]), shape=(cfg.window, cfg.window))


def _learn(bins, inside, center, size, cfg: VoteConfig):
    """Counts of a labelled window: fine target / background (F,) and R-table (C0, K)."""
    f = cells.fine_levels(base=cfg.base, depth=cfg.depth) ** 3
    in_box = _box_mask(center, size, cfg) & inside
    target = weighted_histogram(bins, in_box.astype(jnp.float32), num_bins=f)
    background = weighted_histogram(bins, (inside & ~in_box).astype(jnp.float32), num_bins=f)
    s = cfg.codebook
    p = jnp.arange(cfg.window, dtype=jnp.float32)
    kx = jnp.clip(jnp.floor((p - center[0]) / size[0] * s + s / 2.0), 0, s - 1).astype(jnp.int32)
    ky = jnp.clip(jnp.floor((p - center[1]) / size[1] * s + s / 2.0), 0, s - 1).astype(jnp.int32)
    entry = ky[:, None] * s + kx[None, :]
    level0 = jnp.asarray(cells.fine_to_level(base=cfg.base, depth=cfg.depth, level=0))[bins]
    codebook = weighted_histogram(level0 * s * s + entry, in_box.astype(jnp.float32),
                                  num_bins=cfg.base**3 * s * s).reshape(cfg.base**3, s * s)
    return target, background, codebook


class _Maps(NamedTuple):
    uniqueness: jax.Array  # (N, N) d of each pixel's cell
    unique: jax.Array  # (N, N) bool
    entries: jax.Array  # (N, N, K) R-table counts of each pixel's level-0 cell
    table: cells.CellTable


def _maps(state: VoteState, bins, inside, cfg: VoteConfig, params: VoteParams) -> _Maps:
    table = cells.build_cells(state.target, state.background, base=cfg.base, depth=cfg.depth,
                              theta_u=params.theta_u, min_count=params.min_count)
    d = cells.bin_uniqueness(table)[bins]
    level0 = jnp.asarray(cells.fine_to_level(base=cfg.base, depth=cfg.depth, level=0))[bins]
    return _Maps(uniqueness=d, unique=(d > params.theta_u) & inside, entries=state.codebook[level0], table=table)


_VOTE_FLOOR = 1e-3  # vote likelihood: a candidate with almost no votes costs log(1e-3) ~ -7, not -inf


def _vote_scores(maps: _Maps, cfg: VoteConfig, params: VoteParams):
    """(N, N) float32 Gaussian-weighted center vote scores (5.3-5.6)."""
    share = maps.entries / jnp.maximum(jnp.sum(maps.entries, axis=-1, keepdims=True), 1e-6)
    weights = jnp.where(maps.unique, maps.uniqueness, 0.0)[..., None] * share
    votes = hough.vote_map(weights, offsets=_vote_offsets(cfg))
    return hough.gaussian_scores(votes, sigma=params.vote_sigma * cfg.box_px, radius=cfg.vote_radius)


def _vote_log_likelihood(scores, peak: hough.VotePeak, centers, params: VoteParams):
    """(M,) ``vote_weight * log(score(u) / score(peak))`` of the candidate centers (M, 2) (x, y) px
    of the (H, W) ``scores``, at the nearest pixel clipped to the map; the ratio floored at
    ``_VOTE_FLOOR``."""
    h, w = scores.shape
    at = jnp.clip(jnp.round(centers).astype(jnp.int32), 0, jnp.asarray([w - 1, h - 1]))
    ratio = scores[at[:, 1], at[:, 0]] / jnp.maximum(peak.score, 1e-9)
    return params.vote_weight * jnp.log(jnp.maximum(ratio, _VOTE_FLOOR))


def _confidence_parts(maps: _Maps, inside, center, cfg: VoteConfig, params: VoteParams):
    """The two parts of the confidence map (5.8) around the window-px ``center``.

    Returns (N, N) float32 ``(positive, negative)``: ``d * exp(-dist^2 / (2 sigma^2))`` on pixels
    of unique cells, and ``max(-d, 0)`` on the others; the map is ``positive - background_weight *
    negative``.
    """
    p = jnp.arange(cfg.window, dtype=jnp.float32)
    half = cfg.box_px / (2 * cfg.codebook)
    entry = jnp.asarray(_entry_centers(cfg))
    dx = jnp.maximum(jnp.abs((p - center[0])[:, None] - entry[None, :, 0]) - half, 0.0)  # (N, K)
    dy = jnp.maximum(jnp.abs((p - center[1])[:, None] - entry[None, :, 1]) - half, 0.0)
    dist2 = dy[:, None, :] ** 2 + dx[None, :, :] ** 2  # (N, N, K)
    present = maps.entries >= 0.5
    nearest = jnp.min(jnp.where(present, dist2, jnp.inf), axis=-1)
    sigma = params.conf_sigma * cfg.box_px
    positive = jnp.where(maps.unique, maps.uniqueness * jnp.exp(-nearest / (2.0 * sigma**2)), 0.0)
    negative = jnp.where(maps.unique | ~inside, 0.0, jnp.maximum(-maps.uniqueness, 0.0))
    return positive, negative


def _core(confidence, inside, cfg: VoteConfig):
    """(2,) per-axis size of the best-contrast box / the first box, and its contrast ().

    The surround contrast (:func:`jvtrack.kernels.scale_search.surround_contrast`) of boxes
    ``cfg.core_scales`` x the first box per axis around its center, on the first frame: the
    unique colors may cover only part of the target (a shirt, not the legs), and the target box
    keeps this ratio to the box that fits them.
    """
    f = np.asarray(cfg.core_scales, np.float32)
    fx, fy = np.meshgrid(f, f, indexing="ij")
    pairs = jnp.asarray(np.stack([fx.reshape(-1), fy.reshape(-1)], axis=1))
    scores = scale_search.surround_contrast(confidence, scale_search.valid_rectangle(inside),
                                            _window_center(cfg)[None], pairs * cfg.box_px,
                                            surround=cfg.surround)[0]
    best = jnp.argmax(scores)
    return pairs[best], scores[best]


def _performance(table: cells.CellTable, target_old, target_new, cfg: VoteConfig, params: VoteParams):
    """Lambda (5.10) and the untrusted slots (5.7) of the old partition given new counts.

    Lambda is the intersection of the old and new target counts over the old unique cells, pooled
    onto the coarse
    ``lambda_grid^3`` grid before the intersection (per-cell counts of a few descriptors are too
    noisy to compare one by one), divided by the old total: in [0, 1], 1 when the new box holds
    the same unique descriptors, low under occlusion or drift.
    """
    t_new = cells.pool_levels(target_new, base=cfg.base, depth=cfg.depth)
    unique_old = table.leaf & (table.uniqueness > params.theta_u)
    old_fine = jnp.where(unique_old[table.cell_of_bin], target_old, 0.0)
    new_fine = jnp.where(unique_old[table.cell_of_bin], target_new, 0.0)
    g, q = cells.fine_levels(base=cfg.base, depth=cfg.depth), cfg.lambda_grid
    pool = lambda x: x.reshape(q, g // q, q, g // q, q, g // q).sum(axis=(1, 3, 5))
    old_c, new_c = pool(old_fine), pool(new_fine)
    total = jnp.sum(old_c)
    lam = jnp.where(total > 0, jnp.sum(jnp.minimum(old_c, new_c)) / jnp.maximum(total, 1e-6), 0.0)
    ratio = (table.target + 1.0) / (t_new + 1.0)
    untrusted = unique_old & ((ratio > params.theta_h) | (ratio < params.theta_l))
    return jnp.clip(lam, 0.0, 1.0), untrusted


def _trackability_score(table: cells.CellTable, bins, inside, cfg: VoteConfig, params: VoteParams):
    unique = (cells.bin_uniqueness(table)[bins] > params.theta_u) & inside
    in_box = _box_mask(_window_center(cfg), jnp.full((2,), cfg.box_px, jnp.float32), cfg) & inside
    s_t = jnp.sum(unique & in_box)
    s_b = jnp.sum(unique & ~in_box)
    return (s_t - s_b) / jnp.maximum(jnp.sum(in_box), 1)


# ---------------------------------------------------------------------------------------------
# init / step


def init(frame, box, image_hw, cfg: VoteConfig = DEFAULT, params: VoteParams | None = None) -> VoteState:
    """Learn the representation from the first frame.

    Args:
      frame: (H, W, 3) uint8 RGB (may be zero-padded beyond ``image_hw``).
      box: (4,) float32 ``[x, y, w, h]`` 0-based image px.
      image_hw: (2,) int32 real ``[height, width]``.
      cfg: :class:`VoteConfig` (static).
      params: :class:`VoteParams` (default :func:`default_params`).
    Returns:
      :class:`VoteState`.
    """
    params = default_params() if params is None else params
    box = jnp.asarray(box, jnp.float32)
    bins, inside = _observe(frame, box, image_hw, cfg)
    size = jnp.full((2,), cfg.box_px, jnp.float32)
    target, background, codebook = _learn(bins, inside, _window_center(cfg), size, cfg)
    state = VoteState(
        box=box,
        target=target,
        background=background,
        codebook=codebook,
        vote_ref=jnp.float32(1.0),
        core=jnp.ones((2,), jnp.float32),
        contrast=jnp.float32(1.0),
        # centers in pixel-center coordinates, as step writes them (window_to_image)
        history=jnp.tile(jnp.concatenate([box[:2] + box[2:] / 2.0 - 0.5, box[2:]])[None], (cfg.history, 1)),
        count=jnp.int32(1),
        trackability=jnp.float32(0.0),
        lost=jnp.bool_(False),
    )
    maps = _maps(state, bins, inside, cfg, params)
    ref = hough.peak(_vote_scores(maps, cfg, params)).score
    positive, negative = _confidence_parts(maps, inside, _window_center(cfg), cfg, params)
    core, contrast = _core(positive - params.background_weight * negative, inside, cfg)
    return state._replace(vote_ref=jnp.maximum(ref, 1e-6), core=core, contrast=jnp.maximum(contrast, 1e-3),
                          trackability=_trackability_score(maps.table, bins, inside, cfg, params))


@functools.partial(jax.jit, static_argnames="cfg")
def trackability(frame, box, image_hw, cfg: VoteConfig = DEFAULT, params: VoteParams | None = None) -> Trackability:
    """Track-ability check of a first frame (5.2.1, 4.3, 4.4).

    Args: as :func:`init`.
    Returns:
      :class:`Trackability`: score ``(S_t - S_b) / S_x`` and verdict (``VERDICTS[verdict]``:
      > 0.5 trackable, > 0.2 may be tracked, otherwise cannot be tracked).
    """
    score = init(frame, box, image_hw, cfg, params).trackability
    return from_score(score)


def step(state: VoteState, frame, image_hw, cfg: VoteConfig = DEFAULT, params: VoteParams | None = None):
    """Track one frame.

    Args:
      state: :class:`VoteState` from :func:`init` or the previous step.
      frame: (H, W, 3) uint8 RGB (may be zero-padded beyond ``image_hw``).
      image_hw: (2,) int32 real ``[height, width]``.
      cfg, params: as :func:`init`.
    Returns:
      ``(state, VoteOutput)``.
    """
    params = default_params() if params is None else params
    n = cfg.window
    bins, inside = _observe(frame, state.box, image_hw, cfg)
    maps = _maps(state, bins, inside, cfg, params)
    # motion model, in window px (x and y scale differently: the window is resampled per axis)
    floor = jnp.concatenate([params.center_floor * state.box[2:], jnp.full((2,), params.scale_floor)])
    motion = scale_search.motion_model(state.history, state.count, floor=floor, zero_mean=True)
    px = n / (cfg.window_ratio * state.box[2:])  # window px per image px, (x, y)
    unit = jnp.concatenate([px, jnp.ones((2,), jnp.float32)])
    motion = scale_search.Motion(mean=motion.mean * unit, std=motion.std * unit)
    center0 = _window_center(cfg)
    predicted = center0 + motion.mean[:2]
    # center voting (5.3-5.6) with the vote threshold theta_v
    scores = _vote_scores(maps, cfg, params)
    peak = hough.peak(scores)
    vote = peak.score / state.vote_ref
    trusted = vote >= params.theta_v
    voted = jnp.where(trusted, peak.center, predicted)
    centers = voted + jnp.asarray(_search_shifts(cfg))
    # the votes as a second observation of the center in 5.9 (none when they are not trusted)
    vote_ll = jnp.where(trusted, _vote_log_likelihood(scores, peak, centers, params), 0.0)
    # confidence map (5.8) and MAP state (5.9)
    positive, negative = _confidence_parts(maps, inside, voted, cfg, params)
    found = scale_search.map_search(
        positive - params.background_weight * negative, valid=scale_search.valid_rectangle(inside),
        prev_center=center0,
        prev_size=jnp.full((2,), cfg.box_px, jnp.float32), centers=centers,
        scales=cfg.scales, motion=motion, temperature=params.temperature * state.contrast,
        core=state.core, surround=cfg.surround, center_log_likelihood=vote_ll)
    # performance measure (5.10) and update (5.11) with cell trust (5.7)
    target_new, background_new, codebook_new = _learn(bins, inside, found.center, found.size, cfg)
    lam, untrusted = _performance(maps.table, state.target, target_new, cfg, params)
    lost = lam < params.occlusion
    rate = jnp.where(lost, 0.0, lam**params.learn_power)
    drop = jnp.where(lost, False, untrusted)[maps.table.cell_of_bin]
    blend = lambda old, new: (1.0 - rate) * old + rate * new
    # image box: the scale is kept while lost (an occluder says nothing about the target size)
    scale = jnp.where(lost, 1.0, found.scale)
    wbox = _window_box(state.box, cfg)
    center_img = window_to_image(found.center[None], wbox, out_hw=(n, n))[0]
    size_img = state.box[2:] * scale
    box = _center_box(center_img, size_img)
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
        count=jnp.minimum(state.count + 1, cfg.history),
        trackability=state.trackability,
        lost=lost,
    )
    return new_state, VoteOutput(box=box, score=lam, lost=lost, vote=vote, trackability=state.trackability)


TRACKER = Tracker("vote", init, step, DEFAULT, default_params, trackability)

__all__ = [
    "CANNOT_BE_TRACKED",
    "DEFAULT",
    "MAY_BE_TRACKED",
    "PAPER",
    "TRACKABLE",
    "TRACKER",
    "Trackability",
    "VERDICTS",
    "VoteConfig",
    "VoteOutput",
    "VoteParams",
    "VoteState",
    "default_params",
    "init",
    "step",
    "trackability",
]
