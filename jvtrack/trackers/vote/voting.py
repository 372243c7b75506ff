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

import jax
import jax.numpy as jnp

from jvtrack.kernels import hough
from jvtrack.trackers.vote import model, search
from jvtrack.trackers.vote.config import VoteConfig, VoteParams


def offsets(size, config: VoteConfig):
    """(K, 2) int32 R-table entries' (dx, dy) displacements pixel - center, rounded to window
    px, of a box of (2,) window-px ``size``, clipped to +-``N // 2``."""
    reach = config.window // 2
    d = jnp.round(jnp.asarray(model.entry_fractions(config), jnp.float32) * size)
    d = d.astype(jnp.int32)
    return jnp.clip(d, -reach, reach)


def static_offsets(config: VoteConfig, *, zoom: float = 1.0) -> tuple[tuple[int, int], ...]:
    """:func:`offsets` of the ``B / zoom`` square box of the per-axis window
    (``isotropic=False``), as static ints."""
    return tuple((int(round(dx)), int(round(dy)))
                 for dx, dy in model.entry_fractions(config) * (config.box_px / zoom))


def weights(maps: model.PixelMaps):
    """(N, N, K) float32 vote weight of each pixel for each R-table entry: ``d`` of its unique
    cell times the entry's share of the cell's R-table (0 for pixels of other cells)."""
    share = maps.entries / jnp.maximum(jnp.sum(maps.entries, axis=-1, keepdims=True), 1e-6)
    return jnp.where(maps.unique, maps.uniqueness, 0.0)[..., None] * share


def vote_map(weights, offsets, *, reach: int):
    """(N, N) float32 ``votes[y, x] = sum_k weights[y + dy_k, x + dx_k, k]`` (0 outside) of
    (N, N, K) ``weights`` and traced (K, 2) int32 ``offsets`` within +-``reach`` (static):
    :func:`jvtrack.kernels.hough.vote_map` for offsets known only at run time (the isotropic
    window's box, whose aspect changes)."""
    h, w, _ = weights.shape
    padded = jnp.pad(jnp.moveaxis(weights, -1, 0), ((0, 0), (reach, reach), (reach, reach)))
    shifted = jax.vmap(lambda plane, d: jax.lax.dynamic_slice(
        plane, (reach + d[1], reach + d[0]), (h, w)))(padded, offsets)
    return jnp.sum(shifted, axis=0)


def scores(maps: model.PixelMaps, size, config: VoteConfig, params: VoteParams, *,
           zoom: float = 1.0):
    """(N, N) float32 Gaussian-weighted center vote scores (5.3, 5.5, 5.6) of a window for a
    box of (2,) window-px ``size`` (the step's own window), the Gaussian's sigma ``vote_sigma``
    box sides (B) and its reach ``vote_radius`` px. ``zoom`` (static): the window read covers
    ``zoom`` times the step's window, so the box is ``size / zoom`` in it (the re-detection's
    wide window)."""
    if config.isotropic:
        votes = vote_map(weights(maps), offsets(size / zoom, config), reach=config.window // 2)
    else:
        votes = hough.vote_map(weights(maps), offsets=static_offsets(config, zoom=zoom))
    return hough.gaussian_scores(votes, sigma=params.vote_sigma * config.box_px / zoom,
                                 radius=config.vote_radius)


def log_likelihood(vote_scores, peak: hough.VotePeak, centers, params: VoteParams):
    """(M,) float32 ``vote_weight * log(score(u) / score(peak))`` of (M, 2) (x, y) px candidate
    centers on the (H, W) ``vote_scores``, read at the nearest pixel clipped to the map; the
    ratio floored at :data:`jvtrack.trackers.vote.search.LIKELIHOOD_FLOOR`."""
    h, w = vote_scores.shape
    at = jnp.clip(jnp.round(centers).astype(jnp.int32), 0, jnp.asarray([w - 1, h - 1]))
    return params.vote_weight * search.log_ratio(vote_scores[at[:, 1], at[:, 0]], peak.score)


__all__ = ["log_likelihood", "offsets", "scores", "static_offsets", "vote_map", "weights"]
