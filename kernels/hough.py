"""Generalized Hough voting for a target center (dissertation 5.3-5.6).

Each pixel ``p`` of a window holds, for every entry ``k`` of its cell's spatial codebook
(R-table), a vote weight ``weights[p, k]`` (in the trackers: the cell's uniqueness times the
entry's share of the codebook). Entry ``k`` records a displacement ``offsets[k] = p - center``
seen when the codebook was learned, so the pixel votes for the center ``p - offsets[k]``:

    votes(u) = sum_p sum_k weights[p, k] [u = p - offsets[k]]                          (5.3)

The Gaussian-weighted score of a candidate ``u_i`` sums the votes of its neighbours ``u_k``
with weights ``w(u_k) = exp(-|u_k - u_i|^2 / (2 sigma^2))`` (5.5, 5.6); the center estimate is
its arg max (5.4). Votes that fall outside the window are dropped.

Scale-space voting (as in implicit shape models; not in the text): with the codebook
displacements in box units, a pixel votes for ``p - (s_x dx_k, s_y dy_k)`` at the per-axis box
scale ``(s_x, s_y)``; :func:`scale_scores` gives the Gaussian-weighted score of one center for
every scale pair, so the scale whose votes gather best at the center can be read off the
target's geometry (the votes), not from where the confidence fades.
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


def scale_scores(weights, center, *, offsets, scales, sigma):
    """Gaussian-weighted votes for one center at every per-axis scale pair (scale-space 5.3-5.6).

    ``score[i, j] = sum_p sum_k weights[p, k] exp(-|p - center - (sx_i dx_k, sy_j dy_k)|^2 /
    (2 sigma^2))``: entry ``k`` of a pixel votes for the center at its displacement scaled by
    ``(scales[i], scales[j])``, at sub-pixel precision (no rounding of the scaled offsets), and
    the votes are weighted by a Gaussian of their distance to ``center`` (5.5, 5.6; the full
    Gaussian, unnormalized). Computed as two contractions (x, then y), the Gaussian being
    separable.

    Args:
      weights: (H, W, K) float vote weight of each pixel for each codebook entry.
      center: (2,) float (x, y) px; may be traced.
      offsets: (K, 2) float ``(dx, dy)`` displacements pixel - center at scale 1, px (static or
        traced).
      scales: static sequence of S per-axis scale factors.
      sigma: () float > 0, px; may be traced.
    Returns:
      (S, S) float32 indexed ``[i (s_x), j (s_y)]``.
    """
    weights = jnp.asarray(weights, jnp.float32)
    offsets = jnp.asarray(offsets, jnp.float32)
    if weights.ndim != 3 or offsets.shape != (weights.shape[2], 2):
        raise ValueError(f"scale_scores: weights (H, W, K) and offsets (K, 2) needed, got "
                         f"{weights.shape} and {offsets.shape}")
    h, w, _ = weights.shape
    s = jnp.asarray(scales, jnp.float32)
    center = jnp.asarray(center, jnp.float32)
    inv = 1.0 / (2.0 * jnp.asarray(sigma, jnp.float32) ** 2)
    # (S, W, K) and (S, H, K): Gaussian of each column / row about each scaled vote target
    gx = jnp.exp(-inv * (jnp.arange(w, dtype=jnp.float32)[None, :, None] - center[0]
                         - s[:, None, None] * offsets[None, None, :, 0]) ** 2)
    gy = jnp.exp(-inv * (jnp.arange(h, dtype=jnp.float32)[None, :, None] - center[1]
                         - s[:, None, None] * offsets[None, None, :, 1]) ** 2)
    rows = jnp.einsum("yxk,ixk->iyk", weights, gx)  # (S, H, K)
    return jnp.einsum("iyk,jyk->ij", rows, gy)


def peak(scores) -> VotePeak:
    """The arg max of a (H, W) score map (first in raster order on ties) (5.4)."""
    scores = jnp.asarray(scores, jnp.float32)
    flat = jnp.argmax(scores)
    y, x = jnp.divmod(flat, scores.shape[1])
    return VotePeak(center=jnp.stack([x, y]).astype(jnp.float32), score=scores.reshape(-1)[flat])


__all__ = ["VotePeak", "gaussian_scores", "peak", "scale_scores", "vote_map"]
