"""The chapter-4 color tracker: distinctive target colors and silhouette.

Each frame works on one search window resampled to ``config.window`` x ``config.window`` pixels
(120 in the dissertation), so the per-frame cost does not depend on the image or the target
size. The dissertation does not say how the window is resampled; the default takes the nearest
pixel (``config.interpolation``): it votes only colors that occur in the image (bilinear samples
at a color edge mix two colors into a third bin) and reads one pixel per sample instead of four
(decision record: "Color tracker: search window resampled to the nearest pixel"). Boxes, in the
image and in window pixels, follow :mod:`jvtrack.kernels.boxes`.

1. **Color likelihood voting (4.1).** Pixels are binned in HSV (12 x 12 x 5). For a bin b with
   ``T(b)`` target and ``S(b)`` surround votes, ``V(b) = (T - S) / (T + S + prior)`` in [-1, 1]
   (the mean of the +1 / -1 votes of eq. 4.1). Reading chosen: each region's votes are
   normalized to sum 1 (a vote weighs 1 / region size), so a color spread evenly over target
   and surround scores 0 whatever the surround size (raw counts let the 2x / 3x surrounds
   outvote every target color; decision record: "Color tracker: each region's votes normalized
   to sum 1"). ``prior`` (a pseudo-count, in region fractions) pulls rarely seen bins towards 0.
2. **Two models (4.2).** The short-time model votes the target against a large surround ``B``
   (``config.surround[0]`` times the box, also the search window); the long-time model against a
   small surround ``B_s`` (``config.surround[1]`` times the box). Each model stores its vote
   counts ``(T, S)`` per bin; the long-time histogram of eq. 4.2 is
   ``H_l(b) = T_l(b) max(V_l(b), 0) / Z`` (a distribution over bins).
3. **Confidence maps (4.5, 4.6).** Each window pixel gets ``v_s = max(V_s, 0)`` (negative votes
   carry no evidence of the target) and ``v_l = max(V_l, 0)``; the corrected long-time map is
   ``a v_l + (1 - a) v_s`` with ``a = 0.5``.
4. **Candidates.** Boxes of the previous size at every ``config.stride``-th window pixel are scored
   by their mean short-time confidence (integral image) times a spatial Gaussian motion penalty
   ``exp(-d^2 / 2 (sigma box)^2)`` around the previous center. The best one is *the best
   candidate*.
5. **Silhouette.** The corrected map is thresholded, filtered morphologically (opening then
   closing with a ``config.morph_size`` square), split into connected regions, and the regions
   lying mostly inside the best candidate form the silhouette (cut to the candidate grown by
   twice the allowed size change). Its circum-rectangle (``trim``-quantiles of the silhouette's
   marginals), scaled per axis by the box / circum-rectangle ratio of frame 1 (a silhouette is
   smaller than its annotated box: holes, background inside the box), with size and aspect
   changes bounded relative to the previous box, is the new box. When it is smaller than
   ``params.fallback_fraction`` of the best candidate's area, the segmentation is taken as wrong
   and the best candidate is the new box (4.2.3).
6. **Lambda (4.7) and update (4.8).** New counts are voted with the silhouette as target in the
   surrounds of the new box; Lambda is the histogram intersection of the new and the stored
   long-time histograms (in [0, 1]; the dissertation's "delta" similarity of bins read as the
   overlap of two normalized histograms). The short- and long-time models are blended with
   learning factors ``learn_short * Lambda`` and ``learn_long * Lambda`` (eq. 4.8 with both 1
   in :func:`paper_params`; the defaults 0.15 and 0.05 learn less background while a box drifts;
   decision record: "Color tracker under SRE: a slower short-time model (learn_short 0.15)").
7. **States (4.2.5).** ``Lambda >= track_threshold``: tracked (box and models updated);
   ``lost_threshold <= Lambda < track_threshold``: partially detected (models kept; the box keeps
   its size and moves by ``partial_follow`` towards the best candidate: 0 is the dissertation's
   "the rectangle does not change"); below: lost (box kept). After ``config.redetect_after``
   consecutive lost frames the search window of the next frames is the whole image (at the same
   ``window`` x ``window`` resolution, with the wide ``redetect_sigma`` motion penalty around
   the last position), until a detection reaches ``track_threshold``.

8. **Gray frames (not in chapter 4).** Where the first frame's colors cannot be tracked (eq. 4.3
   score at most 0.2, 4.4) and its window holds no color (every pixel in the lowest saturation
   level, where hue is undefined: a gray frame), ``state.gray`` is set and every step follows
   the target with the correlation filter of :mod:`jvtrack.trackers.filter_fallback` instead of
   the color models, on the same three states (``config.filter_fallback``; decision record:
   "Color tracker: the correlation filter on gray frames"). Chosen once in :func:`init`; the
   step is a ``lax.cond`` on it (under ``vmap``, both branches and a select, so a vmapped
   batch in which no first frame chose the filter steps without it: :func:`batch_config`).

Re-detection under ``vmap``: it is not a second branch but a different crop box for the same
search path (``jnp.where`` on the window), so a batch pays nothing extra for it.

Init (4.2.2): the models are voted with the given box as target, the track-ability score (eq. 4.3)
is computed, the silhouette is segmented from the corrected long-time map inside the box, and both
models are voted again with the silhouette as target. The given box itself is kept (it is the
ground truth of frame 1); the silhouette refines the models, not the box.

Surround presets: the dissertation gives two, :data:`SURROUND_4_2_1` (4.2.1: ``B`` = 2x,
``B_s`` = 1.5x the box) and :data:`SURROUND_4_3_1` (4.3.1: 3x for the distinctive colors, 1x for
the long-time model, read as: the long-time model votes the silhouette against the rest of the
box). :data:`DEFAULT` uses SURROUND_4_2_1 (the 3x window dilutes the short-time model and the 1x
long-time model votes the silhouette against very little; decision record: "Color tracker: the
4.2.1 surrounds are the default").
:data:`PAPER` with :func:`paper_params` is the 4.3.1 setup with the literal learning factor.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jvtrack.kernels import (
    boxes,
    color_space,
    components,
    correlation_filter,
    crops,
    histogram,
    integral,
    morphology,
)
from jvtrack.kernels.materialize import materialize
from jvtrack.trackers import filter_fallback
from jvtrack.trackers import trackability as trackability_check
from jvtrack.trackers.driver import LOST, PARTIAL, TRACKED, Tracker, params_from
from jvtrack.trackers.trackability import Trackability

SURROUND_4_2_1 = (2.0, 1.5)  # (short-time surround = search window, long-time surround) x box
SURROUND_4_3_1 = (3.0, 1.0)



@dataclasses.dataclass(frozen=True)
class ColorConfig:
    """Static configuration (shapes and code paths) of the color tracker."""

    window: int = 120  # search window side after normalization, px
    interpolation: str = "nearest"  # window resampling, "nearest" or "linear" (kernels.crops)
    bins: tuple[int, int, int] = (12, 12, 5)  # H, S, V histogram levels
    surround: tuple[float, float] = SURROUND_4_2_1  # (B, B_s) as multiples of the box w, h
    stride: int = 2  # candidate grid step, window px
    morph_size: int = 3  # side of the square structuring element, window px
    segment_block: int = 4  # block side (window px) on which silhouette connectivity is decided
    redetect_after: int = 5  # consecutive lost frames before whole-image re-detection
    return_mask: bool = False  # add the silhouette (window px) and its window to the output
    # where the first frame's colors cannot be tracked (eq. 4.3 score <= 0.2) and its window
    # has none (a gray frame), follow the target with the correlation filter instead
    # (jvtrack.trackers.filter_fallback)
    filter_fallback: bool = True
    filter_window: float = 2.5  # the filter's window / the box, per axis (KCF's padding 1.5)
    filter_cell: int = 4  # the filter's feature cells, window px (HOG's and KCF's 4)

    def __post_init__(self):
        if self.window < 8 or self.stride < 1 or self.morph_size < 1:
            raise ValueError(f"ColorConfig: window >= 8, stride >= 1, morph_size >= 1: {self}")
        if self.segment_block < 1 or self.window % self.segment_block:
            raise ValueError(f"ColorConfig.segment_block must divide window: {self}")
        if self.window % self.filter_cell or not self.filter_window > 1.0:
            raise ValueError(f"ColorConfig: filter_cell must divide window, filter_window > 1: "
                             f"{self}")
        if not self.surround[0] > 1.0 or not self.surround[1] >= 1.0:
            raise ValueError("ColorConfig.surround must be (> 1, >= 1) box multiples: "
                             f"{self.surround}")


class ColorParams(NamedTuple):
    """Sweepable parameters, () float32 each (vmap / grad over them is allowed)."""

    a: jax.Array  # weight of the long-time map in the corrected map (eq. 4.6)
    count_prior: jax.Array  # pseudo-count of eq. 4.1 votes, in fractions of a region's votes
    seg_threshold: jax.Array  # corrected-confidence threshold of the silhouette
    motion_sigma: jax.Array  # Gaussian motion penalty sigma, in box sizes (per axis)
    redetect_sigma: jax.Array  # the same during whole-image re-detection
    track_threshold: jax.Array  # Lambda >= this: tracked
    lost_threshold: jax.Array  # Lambda < this: lost (in between: partially detected)
    learn_short: jax.Array  # short-time learning factor = learn_short * Lambda (eq. 4.8)
    learn_long: jax.Array  # long-time learning factor = learn_long * Lambda
    max_scale_change: jax.Array  # per frame, relative, per axis (0.02 = +-2%)
    max_aspect_change: jax.Array  # per frame, relative change of w / h
    trim: jax.Array  # quantile trimmed off each side of the silhouette for its circum-rectangle
    fallback_fraction: jax.Array  # circum-rectangle area below this x candidate's: fallback
    silhouette_center: jax.Array  # new center = candidate's + this x (silhouette's - candidate's)
    size_rate: jax.Array  # new size = old + this x (circum-rectangle's - old), then bounded
    partial_follow: jax.Array  # partially detected: fraction of the move to the candidate
    inbox_background: jax.Array  # vote weight of non-silhouette pixels inside the box as surround
    filter_rate: jax.Array  # the fall-back filter's learning rate per tracked frame
    filter_sigma: jax.Array  # its Gaussian label's sigma, in box sides
    filter_lambda: jax.Array  # its regularization, a fraction of its mean energy


def default_params(**overrides) -> ColorParams:
    """:class:`ColorParams` of the defaults, with ``overrides`` (floats) replacing fields.

    ``a`` = 0.5 is the dissertation's (4.3.1, the weight of eq. 4.6); the thresholds, size
    bounds and learning factors were kept or chosen by measurement (decision records: "Color
    tracker: the Lambda thresholds, seg_threshold and size bounds kept on the 19", "Color
    tracker under SRE: a slower short-time model (learn_short 0.15)")."""
    values = dict(
        a=0.5,
        count_prior=0.005,
        seg_threshold=0.3,
        motion_sigma=0.5,
        redetect_sigma=4.0,
        track_threshold=0.3,
        lost_threshold=0.1,
        learn_short=0.15,
        learn_long=0.05,
        max_scale_change=0.02,
        max_aspect_change=0.02,
        trim=0.02,
        fallback_fraction=0.5,
        silhouette_center=1.0,
        size_rate=1.0,
        partial_follow=1.0,
        inbox_background=1.0,
        filter_rate=0.025,
        filter_sigma=0.1,
        filter_lambda=0.01,
    )
    return params_from(ColorParams, values, overrides)


def paper_params() -> ColorParams:
    """The dissertation's literal choices: learning factor = Lambda, box frozen when partial."""
    return default_params(learn_short=1.0, learn_long=1.0, partial_follow=0.0)


PAPER = ColorConfig(surround=SURROUND_4_3_1)  # 4.3.1's experimental setup
# chosen by measurement (decision record: "Color tracker: the 4.2.1 surrounds are the default")
DEFAULT = ColorConfig(surround=SURROUND_4_2_1)


class ColorState(NamedTuple):
    """Tracker carry (fixed shapes)."""

    box: jax.Array  # (4,) float32 [x, y, w, h] image px
    short_counts: jax.Array  # (B, 2) float32 target / surround votes per bin, in box areas
    long_counts: jax.Array  # (B, 2) float32 the same for the long-time model
    rect_to_box: jax.Array  # (2,) float32 box size / silhouette circum-rectangle size (frame 1)
    lost_count: jax.Array  # () int32 consecutive lost frames
    trackability: jax.Array  # () float32 eq. 4.3 score of the first frame
    gray: jax.Array  # () bool a gray first frame whose colors cannot be tracked: the filter follows
    appearance: correlation_filter.Filter  # (C, m, m // 2 + 1), m = window / filter_cell
    filter_ref: jax.Array  # () float32 running mean peak of the filter (0 before the first step)


class ColorOutput(NamedTuple):
    """Per-frame result."""

    box: jax.Array  # (4,) float32 [x, y, w, h] image px
    score: jax.Array  # () float32 Lambda (eq. 4.7) in [0, 1]
    lost: jax.Array  # () bool
    status: jax.Array  # () int32 TRACKED / PARTIAL / LOST
    mask: jax.Array | None  # (window, window) bool silhouette, when config.return_mask
    window: jax.Array | None  # (4,) float32 image box the mask covers, when config.return_mask


# ---------------------------------------------------------------------------------------------
# pieces


def _to_window(box, wbox, n):
    """Image box -> (4,) box in the pixels of the window ``wbox`` (n x n px)."""
    return boxes.to_window(box, wbox, out_hw=(n, n))


def _mask(box, n):
    """(n, n) bool: window pixels of the window-px ``box``."""
    return boxes.mask(box, shape=(n, n))


def _likelihood(counts, prior):
    """(B, 2) target / surround votes -> (B,) V of eq. 4.1 in [-1, 1]."""
    t, s = counts[:, 0], counts[:, 1]
    return (t - s) / (t + s + prior)


def _long_histogram(counts, prior):
    """Eq. 4.2: (B,) distribution ``T max(V, 0) / Z`` (zeros when there is no target vote)."""
    h = counts[:, 0] * jnp.maximum(_likelihood(counts, prior), 0.0)
    z = jnp.sum(h)
    return jnp.where(z > 0, h / jnp.where(z > 0, z, 1.0), 0.0)


class _Window(NamedTuple):
    box: jax.Array  # (4,) image box of the window
    index: jax.Array  # (n, n) int32 HSV bin
    inside: jax.Array  # (n, n) bool inside the real image


def _window(frame, wbox, image_hw, config):
    n = config.window
    rgb, inside = crops.crop_resize(frame, wbox, out_hw=(n, n), image_hw=image_hw,
                                    channels_first=True,
                                    interpolation=config.interpolation)
    # read by the back-projection gather and the histogram scatters: computed once
    index = materialize(
        lambda x: color_space.rgb_bin_index(x, bins=config.bins, channel_axis=0), rgb)
    return _Window(wbox, index, inside)


def _votes(win, target, box, config, params):
    """Short- and long-time (B, 2) vote counts for ``target`` (n, n) bool around ``box``."""
    n = config.window
    in_box = _mask(_to_window(box, win.box, n), n)
    in_short = _mask(_to_window(boxes.scale(box, config.surround[0]), win.box, n), n)
    in_long = _mask(_to_window(boxes.scale(box, config.surround[1]), win.box, n), n)
    background = jnp.where(in_box, params.inbox_background, 1.0) * (win.inside & ~target)
    t = (target & win.inside).astype(jnp.float32)
    weights = jnp.stack([t, background * in_short, background * in_long], axis=-1)
    hist = histogram.weighted_histogram(win.index, weights, num_bins=_num_bins(config))
    total = jnp.sum(hist, axis=0)
    hist = hist / jnp.where(total > 0, total, 1.0)  # each region's votes sum to 1
    return hist[:, :2], hist[:, ::2]


def _num_bins(config):
    return config.bins[0] * config.bins[1] * config.bins[2]


def _corrected_map(win, short_counts, long_counts, params):
    """Short-time map v_s and corrected long-time map (eq. 4.6), (n, n) float32 each."""
    # both models' max(V, 0) back-projected by one gather of (B, 2) rows (one pass over the
    # window's bin indices instead of two)
    table = jnp.maximum(jnp.stack([_likelihood(short_counts, params.count_prior),
                                   _likelihood(long_counts, params.count_prior)], axis=-1), 0.0)
    v = jnp.take(table, win.index, axis=0, mode="clip") * win.inside[..., None]
    v_s, v_l = v[..., 0], v[..., 1]
    return v_s, params.a * v_l + (1 - params.a) * v_s


def _segment(corrected, region, config, params, *, filtered=True):
    """Silhouette: connected regions of the thresholded map lying mostly inside ``region``.

    ``filtered`` (() bool, may be traced) applies the morphological filter first (opening then
    closing); the coarse whole-image window of re-detection skips it (targets are a few px there).
    Connectivity is decided on blocks of ``config.segment_block`` px (a block is foreground when a
    quarter of it is): regions closer than a block merge, and labelling costs a few rounds on a
    (window / block)^2 grid instead of many on the full window.
    """
    fg = corrected > params.seg_threshold
    size = config.morph_size
    smooth = morphology.closing(morphology.opening(fg, size=size), size=size)
    fg = jnp.where(filtered, smooth, fg)
    k, m = config.segment_block, config.window // config.segment_block

    def block_sums(x):  # (n, n) -> (m, m) float32 sums over blocks
        return x.astype(jnp.float32).reshape(m, k, m, k).sum(axis=(1, 3))

    counts = block_sums(fg)
    labels = components.connected_components(counts >= 0.25 * k * k)
    # a region's mask pixels and those inside ``region``: every mask pixel of a block carries the
    # block's label, so block sums scattered by block label equal the per-pixel histogram
    w = jnp.stack([counts, block_sums(fg & region)], axis=-1)
    stats = histogram.weighted_histogram(labels, w, num_bins=m * m + 1)
    keep = (stats[:, 1] >= 0.5 * stats[:, 0]) & (stats[:, 0] > 0)
    keep = keep.at[0].set(False)
    block_keep = keep[labels]
    return jnp.repeat(jnp.repeat(block_keep, k, axis=0), k, axis=1) & fg


def _circum_box(mask, trim):
    """Circum-rectangle (4,) window-px box of a mask, and its pixel count.

    The rectangle spans the ``trim`` to ``1 - trim`` quantiles of the mask's column and row
    marginals (``trim = 0`` is the exact bounding rectangle; a small trim ignores stray pixels).
    """
    count = jnp.sum(mask)
    total = jnp.maximum(count, 1).astype(jnp.float32)

    def span(marginal):
        c = jnp.cumsum(marginal.astype(jnp.float32)) / total
        lo = jnp.sum(c <= trim)  # first index whose cumulative share exceeds trim
        hi = jnp.sum(c < 1 - trim) + 1  # one past the index reaching 1 - trim
        return lo.astype(jnp.float32), hi.astype(jnp.float32)

    x0, x1 = span(jnp.sum(mask, axis=0))
    y0, y1 = span(jnp.sum(mask, axis=1))
    return jnp.stack([x0, y0, x1 - x0, y1 - y0]), count


def _best_candidate(v_s, win, box, sigma, config):
    """Best box of the previous size (window px) under the motion penalty, and its score."""
    n, st = config.window, config.stride
    centers = jnp.arange(st // 2, n, st, dtype=jnp.int32)

    def grid(box, wbox, sigma):  # (m,) corner and penalty vectors per axis, computed once
        prev_box = _to_window(box, wbox, n)
        bwh = jnp.maximum(jnp.round(prev_box[2:]), 1.0).astype(jnp.int32)  # (w, h) window px
        prev = boxes.center(prev_box)  # previous center, window px
        lo = [centers - bwh[k] // 2 for k in range(2)]
        # the candidate of corner lo and size bwh has its center at lo + (bwh - 1) / 2
        mid = [lo[k].astype(jnp.float32) + (bwh[k] - 1).astype(jnp.float32) / 2 for k in range(2)]
        d = [(mid[k] - prev[k]) / (sigma * bwh[k]) for k in range(2)]
        return lo, [jnp.exp(-0.5 * dk * dk) for dk in d], bwh  # exp(-d^2 / 2) splits per axis

    (x0, y0), (gx, gy), bwh = materialize(grid, box, win.box, sigma)
    ii = integral.integral_image(v_s)
    sums = integral.box_sums(ii, x0[None, :], y0[:, None], x0[None, :] + bwh[0],
                             y0[:, None] + bwh[1])
    sums = sums / (bwh[0] * bwh[1]).astype(jnp.float32)
    score = sums * gy[:, None] * gx[None, :]
    k = jnp.argmax(score)
    iy, ix = k // centers.shape[0], k % centers.shape[0]
    best = jnp.stack([x0[ix], y0[iy], bwh[0], bwh[1]]).astype(jnp.float32)
    return best, sums[iy, ix]


def _constrain(new_wh, old_wh, params):
    """Bound per-axis size changes and the aspect change relative to the previous box."""
    d = params.max_scale_change
    wh = jnp.clip(new_wh, old_wh * (1 - d), old_wh * (1 + d))
    old_aspect = old_wh[0] / old_wh[1]
    aspect = jnp.clip(wh[0] / wh[1], old_aspect * (1 - params.max_aspect_change),
                      old_aspect * (1 + params.max_aspect_change))
    area = wh[0] * wh[1]
    return jnp.stack([jnp.sqrt(area * aspect), jnp.sqrt(area / aspect)])


# ---------------------------------------------------------------------------------------------
# public


def _first_votes(frame, box, image_hw, config, params):
    wbox = boxes.scale(box, config.surround[0])
    win = _window(frame, wbox, image_hw, config)
    in_box = _mask(_to_window(box, wbox, config.window), config.window)
    short, long_ = _votes(win, in_box, box, config, params)
    return win, in_box, short, long_


def _trackability(win, in_box, short, params):
    is_target = histogram.backproject(_likelihood(short, params.count_prior), win.index) > 0
    return trackability_check.score(is_target, in_box, win.inside)


def trackability(frame, box, image_hw, *, config: ColorConfig, params: ColorParams,
                 weights=None) -> Trackability:
    """Track-ability of ``box`` in the first ``frame`` (eqs. 4.3, 4.4).

    The pixels voting target are those whose color has ``V_s > 0``, in the search window (the
    short-time surround ``B``): :func:`jvtrack.trackers.trackability.score`; verdict TRACKABLE
    above 0.5, MAY_BE_TRACKED above 0.2, else CANNOT_BE_TRACKED.

    Args:
      frame, box, image_hw, config, params, weights: as for :func:`init`.
    Returns:
      :class:`Trackability` (score () float32, verdict () int32).
    """
    del weights  # the color tracker has none
    frame = jnp.asarray(frame)
    image_hw = jnp.asarray(image_hw, jnp.int32)
    win, in_box, short, _ = _first_votes(frame, jnp.asarray(box, jnp.float32), image_hw, config,
                                         params)
    return trackability_check.from_score(_trackability(win, in_box, short, params))


def init(frame, box, image_hw, *, config: ColorConfig, params: ColorParams,
         weights=None) -> ColorState:
    """Build the color models from the first frame (4.2.2).

    Args:
      frame: (H, W, 3) uint8 RGB (may be zero-padded beyond ``image_hw``).
      box: (4,) float32 [x, y, w, h] 0-based image px.
      image_hw: (2,) int32 real [height, width].
      config: :class:`ColorConfig` (static); params: :class:`ColorParams`.
      weights: ignored (the color tracker has no weights; the protocol's argument).
    Returns:
      :class:`ColorState`.
    """
    del weights
    box = jnp.asarray(box, jnp.float32)
    win, in_box, short, long_ = _first_votes(frame, box, image_hw, config, params)
    score = _trackability(win, in_box, short, params)
    _, corrected = _corrected_map(win, short, long_, params)
    sil = _segment(corrected, in_box, config, params) & in_box
    # a silhouette of less than a tenth of the box is no segmentation: keep the box as target
    sil = jnp.where(jnp.sum(sil) >= 0.1 * jnp.sum(in_box & win.inside), sil, in_box)
    short, long_ = _votes(win, sil, box, config, params)
    sil_box, _ = _circum_box(sil, params.trim)
    ratio = _to_window(box, win.box, config.window)[2:] / jnp.maximum(sil_box[2:], 1.0)
    gray = config.filter_fallback & (score <= trackability_check.THRESHOLDS[1]) & _achromatic(
        win, config)
    filt = filter_fallback.train(frame, box, image_hw, sigma=params.filter_sigma,
                                 **_filter_geometry(config))
    return ColorState(box, short, long_, jnp.clip(ratio, 1.0, 3.0), jnp.int32(0), score, gray,
                      filt, jnp.float32(0.0))


def _achromatic(win, config):
    """() bool: every in-image pixel of the window is in the lowest saturation level (S < 1 /
    ``bins[1]``, where hue is undefined or noise): a gray frame."""
    saturation = (win.index // config.bins[2]) % config.bins[1]
    return jnp.all((saturation == 0) | ~win.inside)


def _filter_geometry(config):
    return dict(ratio=config.filter_window, n=config.window, cell=config.filter_cell)


def step(state: ColorState, frame, image_hw, *, config: ColorConfig, params: ColorParams,
         weights=None):
    """Track one frame (4.2.3-4.2.5), or follow it with the correlation filter where the first
    frame was gray and its colors could not be tracked (``state.gray``;
    :mod:`jvtrack.trackers.filter_fallback`).

    Args:
      state: :class:`ColorState`; frame: (H, W, 3) uint8 RGB (may be zero-padded);
      image_hw: (2,) int32 real [height, width]; config, params, weights: as for :func:`init`.
    Returns:
      ``(state, ColorOutput)``.
    """
    del weights
    if not config.filter_fallback:
        return _color_step(state, frame, image_hw, config, params)
    return jax.lax.cond(state.gray,
                        lambda: _filter_step(state, frame, image_hw, config, params),
                        lambda: _color_step(state, frame, image_hw, config, params))


def _filter_step(state, frame, image_hw, config, params):
    """4.2.5's states on the correlation filter's confidence (its peak over its running mean
    peak, read as Lambda): tracked, the box is the filter's and the filter learns; partially
    detected, the box keeps its size and follows the peak by ``partial_follow``; lost, the box
    stays."""
    box = state.box
    d = params.max_scale_change
    found = filter_fallback.locate(state.appearance, frame, box, image_hw,
                                   jnp.stack([1.0 - d, 1.0, 1.0 + d]),
                                   regularization=params.filter_lambda,
                                   **_filter_geometry(config))
    ref = jnp.where(state.filter_ref > 0, state.filter_ref, found.peak)
    confidence = found.peak / jnp.maximum(ref, 1e-9)
    tracked = confidence >= params.track_threshold
    lost = confidence < params.lost_threshold
    hw = jnp.asarray(image_hw, jnp.float32)
    center = jnp.clip(boxes.center(found.box), 0.0, hw[::-1] - 1)
    old_center = boxes.center(box)
    part_center = old_center + params.partial_follow * (center - old_center)
    out_box = jnp.where(tracked, boxes.from_center(center, found.box[2:]),
                        jnp.where(lost, box, boxes.from_center(part_center, box[2:])))
    rate = jnp.where(tracked, params.filter_rate, 0.0)
    # learned from the window it was found in, the label on the peak (as the vote tracker's)
    new = filter_fallback.train_on(found.features, found.inside, found.center,
                                   ratio=config.filter_window, cell=config.filter_cell,
                                   sigma=params.filter_sigma)
    new_state = state._replace(
        box=out_box,
        lost_count=jnp.where(tracked, 0, jnp.where(lost, state.lost_count + 1,
                                                    state.lost_count)).astype(jnp.int32),
        appearance=correlation_filter.blend(state.appearance, new, rate),
        filter_ref=(1 - rate) * ref + rate * found.peak,
    )
    status = jnp.where(tracked, TRACKED, jnp.where(lost, LOST, PARTIAL)).astype(jnp.int32)
    n = config.window
    out = ColorOutput(
        box=out_box,
        score=jnp.clip(confidence, 0.0, 1.0).astype(jnp.float32),
        lost=lost,
        status=status,
        mask=jnp.zeros((n, n), bool) if config.return_mask else None,
        window=boxes.scale(box, config.filter_window) if config.return_mask else None,
    )
    return new_state, out


def _color_step(state, frame, image_hw, config, params):
    """Step 4.2.3-4.2.5 on the color models."""
    n = config.window
    box = state.box
    hw = jnp.asarray(image_hw, jnp.float32)
    redetect = state.lost_count >= config.redetect_after
    wbox = jnp.where(redetect, boxes.image_box(image_hw), boxes.scale(box, config.surround[0]))
    win = _window(frame, wbox, image_hw, config)

    v_s, corrected = _corrected_map(win, state.short_counts, state.long_counts, params)
    sigma = jnp.where(redetect, params.redetect_sigma, params.motion_sigma)
    cand, cand_score = _best_candidate(v_s, win, box, sigma, config)  # window px
    # no target color anywhere in the window: the previous box is the only candidate
    cand = jnp.where(cand_score > 0, cand, _to_window(box, wbox, n))
    sil = _segment(corrected, _mask(cand, n), config, params, filtered=~redetect)
    sil = sil & _mask(boxes.scale(cand, 1 + 2 * params.max_scale_change), n)
    sil_box, sil_count = _circum_box(sil, params.trim)
    sil_box = boxes.scale(sil_box, state.rect_to_box)  # circum-rectangle -> box size
    fallback = (sil_count == 0) | (sil_box[2] * sil_box[3]
                                   < params.fallback_fraction * cand[2] * cand[3])
    found = boxes.to_image(jnp.where(fallback, cand, sil_box), wbox, out_hw=(n, n))
    cand_center = boxes.center(boxes.to_image(cand, wbox, out_hw=(n, n)))
    center = boxes.center(found)
    center = cand_center + params.silhouette_center * (center - cand_center)
    wh = box[2:] + params.size_rate * (found[2:] - box[2:])
    wh = _constrain(wh, box[2:], params)
    center = jnp.clip(center, 0.0, hw[::-1] - 1)  # the target center stays in the image
    new_box = boxes.from_center(center, wh)

    target = sil & _mask(_to_window(new_box, wbox, n), n)
    short_new, long_new = _votes(win, target, new_box, config, params)
    lam = jnp.sum(jnp.minimum(_long_histogram(long_new, params.count_prior),
                              _long_histogram(state.long_counts, params.count_prior)))

    tracked = lam >= params.track_threshold
    lost = lam < params.lost_threshold
    partial = ~tracked & ~lost & ~redetect
    old_center = boxes.center(box)
    part_center = old_center + params.partial_follow * (cand_center - old_center)
    part_box = boxes.from_center(part_center, box[2:])
    out_box = jnp.where(tracked, new_box, jnp.where(partial, part_box, box))

    rate_s = jnp.where(tracked, jnp.clip(params.learn_short * lam, 0, 1), 0.0)
    rate_l = jnp.where(tracked, jnp.clip(params.learn_long * lam, 0, 1), 0.0)
    new_state = ColorState(
        box=out_box,
        short_counts=(1 - rate_s) * state.short_counts + rate_s * short_new,
        long_counts=(1 - rate_l) * state.long_counts + rate_l * long_new,
        rect_to_box=state.rect_to_box,
        lost_count=jnp.where(tracked, 0, jnp.where(lost | redetect, state.lost_count + 1,
                                                    state.lost_count)),
        trackability=state.trackability,
        gray=state.gray,
        appearance=state.appearance,
        filter_ref=state.filter_ref,
    )
    status = jnp.where(tracked, TRACKED, jnp.where(partial, PARTIAL, LOST)).astype(jnp.int32)
    out = ColorOutput(
        box=out_box,
        score=lam.astype(jnp.float32),
        lost=status == LOST,
        status=status,
        mask=sil if config.return_mask else None,
        window=wbox if config.return_mask else None,
    )
    return new_state, out


def batch_config(config: ColorConfig, states: ColorState) -> ColorConfig:
    """The config a vmapped batch (:func:`jvtrack.trackers.driver.track_batch`) steps with,
    given its batched init ``states``: without the filter's branch when no sequence's first
    frame chose it (under ``vmap`` the ``lax.cond`` on ``gray`` computes both branches)."""
    if config.filter_fallback and not bool(jnp.any(states.gray)):
        return dataclasses.replace(config, filter_fallback=False)
    return config


TRACKER = Tracker(name="color", init=init, step=step, default_config=DEFAULT,
                  default_params=default_params, trackability=trackability, load_weights=None,
                  batch_config=batch_config)
