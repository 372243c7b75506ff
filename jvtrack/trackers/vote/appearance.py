"""The appearance observation (``config.appearance``; not in the dissertation): a correlation
filter on the search window as a further observation of center and scale in 5.9.

The filter is :mod:`jvtrack.kernels.correlation_filter` (MOSSE / DSST's linear filter on the
window's gray level and gradient orientations, on cells of ``filter_cell`` px). The color
votes place the target by colors alone and their model follows the learning factor of 5.11;
the filter sees the target's structure and keeps a long memory (``filter_rate`` a frame). The
readings chosen:

- Training: the label is a Gaussian of ``filter_sigma`` box sides peaked on the box's center;
  the filter learns from the features of the cells within ``filter_support`` times the box only
  (0: the whole window), weighted by their share of in-image pixels, so that a textured
  background that stays put does not hold the box still while the target moves (CSRT's
  spatial reliability, in its simplest form); it does not learn while lost.
- Center: ``filter_weight * log(r(u) / r_peak)`` for each candidate center (the response
  sampled bilinearly on the cells, the ratio floored as the votes'), and the candidate centers
  are searched around its peak too (every second px within ``search_radius``).
- Scale: its peak response on windows of the box scaled by each of ``config.filter_scales``,
  interpolated in log scale at ``sqrt(s_x s_y)``, observes the scale with
  ``filter_scale_weight``.

Without it (``appearance=False``) the tracker is chapter 5's alone, and the state carries an
empty filter (C = 0 channels).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.kernels import boxes, correlation_filter, hough
from jvtrack.trackers.vote import search, window
from jvtrack.trackers.vote.config import VoteConfig, VoteParams


class Response(NamedTuple):
    """The filter's response to one window (n = N / ``filter_cell`` cells a side)."""

    scores: jax.Array  # (n, n) float32 response on the cells
    peak: hough.VotePeak  # its arg max, in cells, and the peak response
    center: jax.Array  # (2,) float32 (x, y) window px of the peak


def features(rgb, config: VoteConfig):
    """(C, n, n) float32 filter features of a (3, N, N) float32 RGB window in [0, 255], on
    n = N / ``filter_cell`` cells (:func:`jvtrack.kernels.correlation_filter.features`); C = 0
    without ``config.appearance``."""
    n = config.window // config.filter_cell
    return (correlation_filter.features(rgb, cell=config.filter_cell) if config.appearance
            else jnp.zeros((0, n, n), jnp.float32))


def train(feats, inside, center, size, config: VoteConfig,
          params: VoteParams) -> correlation_filter.Filter:
    """The filter of one window's (C, n, n) features, its label peaked at the window-px (2,)
    ``center``, learned from the cells within ``filter_support`` times the (2,) box ``size``
    (window px) around it, weighted by their share of in-image pixels (``inside``: (N, N)
    bool)."""
    cell = config.filter_cell
    support = jnp.where(params.filter_support > 0,
                        window.box_mask(center, size * params.filter_support, config),
                        True) & inside
    return correlation_filter.train_at(feats, support, center,
                                       sigma=params.filter_sigma * config.box_px / cell,
                                       cell=cell)


def locate(filt: correlation_filter.Filter, feats, config: VoteConfig,
           params: VoteParams) -> Response:
    """The filter's :class:`Response` to a window's (C, n, n) features."""
    scores = correlation_filter.response(filt, feats, regularization=params.filter_lambda)
    peak = hough.peak(scores)
    center = correlation_filter.from_cells(peak.center, cell=config.filter_cell)
    return Response(scores=scores, peak=peak, center=center)


def candidates(response: Response, config: VoteConfig):
    """(M, 2) float32 candidate centers around the filter's peak, every second px within
    ``search_radius``."""
    return response.center + jnp.asarray(search.shifts(config, step=2))


def center_log_likelihood(response: Response, centers, config: VoteConfig, params: VoteParams):
    """(M,) float32 ``filter_weight * log(r(u) / r_peak)`` of (M, 2) window-px centers, the
    response sampled bilinearly on the cells, the ratio floored
    (:func:`jvtrack.trackers.vote.search.log_ratio`)."""
    at = correlation_filter.sample(
        response.scores, correlation_filter.to_cells(centers, cell=config.filter_cell))
    return params.filter_weight * search.log_ratio(at, response.peak.score)


def scale_log_likelihood(filt: correlation_filter.Filter, box, frame, image_hw, peak,
                         config: VoteConfig, params: VoteParams):
    """(S, S) float32 ``filter_scale_weight * log(p(sqrt(s_x s_y)) / max p)`` for the scale pairs
    of ``config.scales``.

    ``p(g)`` is the peak of the filter's response to the window of the (4,) image-px ``box``
    scaled by ``g`` (each of ``config.filter_scales``; resampled to the same window px, so a
    target grown by ``g`` looks as the filter learned it), interpolated linearly in ``log g``
    (clamped at the ends); peaks floored as in :func:`jvtrack.trackers.vote.search.log_ratio`.
    ``peak`` () is the peak at scale 1 (the step's own window); ``frame`` (H, W, 3) uint8 RGB
    and ``image_hw`` (2,) int32 as in the step.
    """
    peaks = []
    for g in config.filter_scales:
        if g == 1.0:
            peaks.append(peak)
        else:
            rgb, _ = window.crop(frame, boxes.scale(box, g), image_hw, config)
            f = correlation_filter.features(rgb, cell=config.filter_cell)
            peaks.append(jnp.max(correlation_filter.response(
                filt, f, regularization=params.filter_lambda)))
    peaks = jnp.stack(peaks)
    log_p = search.log_ratio(peaks, jnp.max(peaks))
    s = np.log(np.asarray(config.scales, np.float32))
    iso = jnp.asarray(0.5 * (s[:, None] + s[None, :]))
    order = np.argsort(config.filter_scales)
    at = jnp.interp(iso, jnp.asarray(np.log(np.asarray(config.filter_scales, np.float32))[order]),
                    log_p[order])
    return params.filter_scale_weight * at


def update(filt: correlation_filter.Filter, feats, inside, center, size, lost,
           config: VoteConfig, params: VoteParams) -> correlation_filter.Filter:
    """The running mean of the filter and the one :func:`train` learns from this window at the
    found box, at ``filter_rate`` (0 when () bool ``lost``)."""
    return correlation_filter.blend(filt, train(feats, inside, center, size, config, params),
                                    jnp.where(lost, 0.0, params.filter_rate))


__all__ = ["Response", "candidates", "center_log_likelihood", "features", "locate",
           "scale_log_likelihood", "train", "update"]
