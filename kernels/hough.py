"""Generalized Hough voting for a target center (dissertation 5.3-5.6).

Each pixel ``p`` of a window holds, for every entry ``k`` of its cell's spatial codebook
(R-table), a vote weight ``weights[p, k]`` (in the trackers: the cell's uniqueness times the
entry's share of the codebook). Entry ``k`` records a displacement ``offsets[k] = p - center``
seen when the codebook was learned, so the pixel votes for the center ``p - offsets[k]``:

    votes(u) = sum_p sum_k weights[p, k] [u = p - offsets[k]]                          (5.3)

The Gaussian-weighted score of a candidate ``u_i`` sums the votes of its neighbors ``u_k``
with weights ``w(u_k) = exp(-|u_k - u_i|^2 / (2 sigma^2))`` (5.5, 5.6); the center estimate is
its arg max (5.4). Votes that fall outside the window are dropped.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from jvtrack.kernels.filters import gaussian_kernel1d, separable_filter


class VotePeak(NamedTuple):
    """The best center of a score map."""

    center: jnp.ndarray  # (2,) float32 (x, y) window px of the arg max
    score: jnp.ndarray  # () float32 score at the arg max


def vote_map(weights, *, offsets):
    """Accumulate center votes (5.3).

    Args:
      weights: (H, W, K) float vote weight of each pixel for each codebook entry.
      offsets: static sequence of K ``(dx, dy)`` integer displacements pixel - center, px.
    Returns:
      (H, W) float32 ``votes[y, x] = sum_k weights[y + dy_k, x + dx_k, k]`` (0 outside).
    """
    weights = jnp.asarray(weights, jnp.float32)
    offsets = tuple((int(dx), int(dy)) for dx, dy in offsets)
    if weights.ndim != 3 or weights.shape[2] != len(offsets):
        raise ValueError(f"vote_map: weights must be (H, W, {len(offsets)}), got {weights.shape}")
    h, w, _ = weights.shape
    r = max([0] + [max(abs(dx), abs(dy)) for dx, dy in offsets])
    padded = jnp.pad(weights, ((r, r), (r, r), (0, 0)))
    votes = jnp.zeros((h, w), jnp.float32)
    for k, (dx, dy) in enumerate(offsets):
        votes = votes + padded[r + dy:r + dy + h, r + dx:r + dx + w, k]
    return votes


def gaussian_scores(votes, *, sigma, radius: int):
    """Gaussian-weighted vote scores of every candidate center (5.5, 5.6).

    ``score(u_i) = sum_{|u_k - u_i|_inf <= radius} g(u_k - u_i) votes(u_k)`` with the separable
    Gaussian taps of :func:`jvtrack.kernels.filters.gaussian_kernel1d` (normalized to sum 1 per
    axis, so a uniform vote map keeps its value; the 1 / (sqrt(2 pi) sigma) of 5.6 is the same
    up to that constant). Outside the window the votes are 0 (no border reflection).

    Args:
      votes: (H, W) float vote map.
      sigma: () float > 0, px; may be traced.
      radius: static int >= 0, px.
    Returns:
      (H, W) float32.
    """
    votes = jnp.asarray(votes, jnp.float32)
    if votes.ndim != 2:
        raise ValueError(f"gaussian_scores: votes must be (H, W), got {votes.shape}")
    return separable_filter(votes, gaussian_kernel1d(sigma, radius=radius), border="constant")


def peak(scores) -> VotePeak:
    """The arg max of a (H, W) score map (first in raster order on ties) (5.4)."""
    scores = jnp.asarray(scores, jnp.float32)
    flat = jnp.argmax(scores)
    y, x = jnp.divmod(flat, scores.shape[1])
    return VotePeak(center=jnp.stack([x, y]).astype(jnp.float32), score=scores.reshape(-1)[flat])


__all__ = ["VotePeak", "gaussian_scores", "peak", "vote_map"]
