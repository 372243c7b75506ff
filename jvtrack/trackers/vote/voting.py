"""Target center voting (section 5.2.2, eqs. 5.3-5.6) with the model's R-tables.

A pixel of a unique cell (``d > theta_u``) votes for the center at its position minus each
R-table entry of its cell, weighted by ``d`` times the entry's share of the cell's R-table (the
share, rather than one vote per entry as in 5.3, keeps big cells from dominating); the votes are
Gaussian-weighted (5.5, 5.6, :mod:`jvtrack.kernels.hough`) and their arg max is the center
(5.4). The step trusts the vote when its peak is at least ``theta_v`` of the reference peak (the
model voting on its own first frame, then blended with the learning factor); it then searches
the candidate centers around it, and the votes are a second observation of the center in 5.9
(:func:`log_likelihood`).
"""
from __future__ import annotations

import jax.numpy as jnp

from jvtrack.kernels import hough
from jvtrack.trackers.vote import model, search
from jvtrack.trackers.vote.config import VoteConfig, VoteParams


def offsets(config: VoteConfig) -> tuple[tuple[int, int], ...]:
    """The K R-table entries' (dx, dy) displacements pixel - center, rounded to window px."""
    return tuple((int(round(dx)), int(round(dy))) for dx, dy in model.entry_centers(config))


def weights(maps: model.PixelMaps):
    """(N, N, K) float32 vote weight of each pixel for each R-table entry: ``d`` of its unique
    cell times the entry's share of the cell's R-table (0 for pixels of other cells)."""
    share = maps.entries / jnp.maximum(jnp.sum(maps.entries, axis=-1, keepdims=True), 1e-6)
    return jnp.where(maps.unique, maps.uniqueness, 0.0)[..., None] * share


def scores(maps: model.PixelMaps, config: VoteConfig, params: VoteParams):
    """(N, N) float32 Gaussian-weighted center vote scores (5.3, 5.5, 5.6) of a window, the
    Gaussian's sigma ``vote_sigma`` box sides and its reach ``vote_radius`` px."""
    votes = hough.vote_map(weights(maps), offsets=offsets(config))
    return hough.gaussian_scores(votes, sigma=params.vote_sigma * config.box_px,
                                 radius=config.vote_radius)


def log_likelihood(vote_scores, peak: hough.VotePeak, centers, params: VoteParams):
    """(M,) float32 ``vote_weight * log(score(u) / score(peak))`` of (M, 2) (x, y) px candidate
    centers on the (H, W) ``vote_scores``, read at the nearest pixel clipped to the map; the
    ratio floored at :data:`jvtrack.trackers.vote.search.LIKELIHOOD_FLOOR`."""
    h, w = vote_scores.shape
    at = jnp.clip(jnp.round(centers).astype(jnp.int32), 0, jnp.asarray([w - 1, h - 1]))
    return params.vote_weight * search.log_ratio(vote_scores[at[:, 1], at[:, 0]], peak.score)


__all__ = ["log_likelihood", "offsets", "scores", "weights"]
