"""The votes and the filter weighed by their per-frame sharpness (``config.sharpness_weighting``;
not in chapter 5).

The center's log-likelihood in 5.9 adds the votes' term (``vote_weight``) and the filter's
(``filter_weight``, :mod:`~jvtrack.trackers.vote.appearance`) with fixed weights. With this
switch each term's weight follows how sharp its map is on this frame against how sharp it
usually is, so that a flat filter response (an appearance change, motion blur) gives the votes
the say and a flat vote map (the colors spread over the window) gives it to the filter:

- sharpness: the peak-to-sidelobe ratio (MOSSE's PSR, Bolme et al., CVPR 2010) ``(peak - mean)
  / std`` of the map outside a square of ``+-box_px / 4`` window px around its peak
  (:data:`EXCLUDE`; on the filter's cells, that many cells), floored at 0;
- ``s_v = PSR_votes / R_v``, ``s_f = PSR_filter / R_f``, with ``R`` each map's running mean
  PSR (:func:`reference`: the first step's own PSR, then blended at ``filter_rate``, the
  filter's memory, on frames not lost; not from the first frame, where the filter answers
  the very window it learned from); each map on its own scale, so "equally sharp" means each as
  sharp as it usually is;
- weights ``2 s_v / (s_v + s_f)`` on the votes' term and ``2 s_f / (s_v + s_f)`` on the
  filter's: both 1 (today's ``vote_weight`` and ``filter_weight``) when ``s_v = s_f``, their
  sum always 2. On frames whose votes are not trusted (``theta_v``) the votes have no term and
  the filter keeps its weight (1).
"""
from __future__ import annotations

import jax.numpy as jnp

from jvtrack.kernels import hough
from jvtrack.trackers.vote import appearance, model
from jvtrack.trackers.vote.config import VoteConfig, VoteParams

EXCLUDE = 0.25  # half side of the peak's square left out of the sidelobe, in box sides
_FLOOR = 1e-3  # sharpness floor (a flat map), so that two flat maps weigh the same


def peak_to_sidelobe(scores, peak: hough.VotePeak, exclude: float):
    """() float32 ``(peak - mean) / std`` of the (H, W) ``scores`` outside the square of
    ``+-exclude`` px (static) around ``peak.center`` (x, y px), floored at 0 (std floored at
    1e-9)."""
    h, w = scores.shape
    y = jnp.arange(h, dtype=jnp.float32)[:, None]
    x = jnp.arange(w, dtype=jnp.float32)[None, :]
    side = (jnp.abs(x - peak.center[0]) > exclude) | (jnp.abs(y - peak.center[1]) > exclude)
    n = jnp.maximum(jnp.sum(side), 1)
    mean = jnp.sum(jnp.where(side, scores, 0.0)) / n
    std = jnp.sqrt(jnp.sum(jnp.where(side, (scores - mean) ** 2, 0.0)) / n)
    return jnp.maximum((peak.score - mean) / jnp.maximum(std, 1e-9), 0.0)


def of_maps(vote_scores, vote_peak: hough.VotePeak, response: appearance.Response,
            config: VoteConfig):
    """(2,) float32 PSR of the (N, N) vote scores (their peak ``vote_peak``) and of the filter's
    :class:`~jvtrack.trackers.vote.appearance.Response`, each leaving out ``+-EXCLUDE`` box
    sides around its peak (window px, and cells of ``filter_cell`` px)."""
    exclude = EXCLUDE * config.box_px
    return jnp.stack([peak_to_sidelobe(vote_scores, vote_peak, exclude),
                      peak_to_sidelobe(response.scores, response.peak,
                                       exclude / config.filter_cell)])


def weights(sharp, reference, trusted):
    """The votes' and the filter's weight factors, () float32 each.

    Args:
      sharp: (2,) float32 this frame's PSR of the votes and of the filter.
      reference: (2,) float32 their usual PSR (:func:`reference`).
      trusted: () bool the votes pass theta_v (otherwise the filter's factor is 1).
    Returns:
      ``(w_votes, w_filter)``: ``2 s / (s_v + s_f)`` of ``s = max(sharp / reference, 1e-3)``.
    """
    s = jnp.maximum(sharp / jnp.maximum(reference, 1e-9), _FLOOR)
    w = 2.0 * s / jnp.sum(s)
    return w[0], jnp.where(trusted, w[1], 1.0)


def reference(previous, sharp):
    """(2,) float32 usual PSR of the votes and the filter for this frame: the state's running
    mean ``previous``, or this frame's (2,) ``sharp`` where it holds none yet (0: the state
    after init)."""
    return jnp.where(previous > 0, previous, sharp)


def next_reference(reference, sharp, lost, params: VoteParams):
    """(2,) float32 running mean PSR for the next frame: this frame's ``reference`` blended
    with its (2,) ``sharp`` at ``filter_rate``, kept as it is on a lost frame (() bool
    ``lost``)."""
    return model.blend(reference, sharp, jnp.where(lost, 0.0, params.filter_rate))


__all__ = ["EXCLUDE", "next_reference", "of_maps", "peak_to_sidelobe", "reference", "weights"]
