"""Posterior state search: scale per axis and center under a Gaussian motion model (5.9).

The state is ``(s_x, s_y, u_x, u_y)``. The observation model is the confidence map summed over
the candidate box, ``C(X)`` (box sums from an integral image), as a Gibbs likelihood
``p(Y | X) ~ exp(C(X) / temperature)`` (the text's ``p(Y | X) ~ C(X)`` with the confidence read
as a log-likelihood, so that the sum of a signed map can rank boxes); the motion model is a Gaussian on the change of the state from the previous frame,
``(du_x, du_y, ds_x, ds_y)`` with ``ds = s - 1``, whose mean and diagonal covariance come from
the recent track (:func:`motion_model`). The estimate is the arg max of their product over a
fixed set of candidate centers and per-axis scales.

A box of center ``(cx, cy)`` and size ``(w, h)`` covers the pixels whose centers lie in
``[cx - w / 2, cx + w / 2) x [cy - h / 2, cy + h / 2)`` (pixel centers at integer coordinates).
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from jvtrack.kernels.integral import box_sums, integral_image


class Motion(NamedTuple):
    """Gaussian motion model on ``(du_x, du_y, ds_x, ds_y)``."""

    mean: jnp.ndarray  # (4,) float32 mean change per frame: center px, scale ratio - 1
    std: jnp.ndarray  # (4,) float32 standard deviations (> 0)


class SearchResult(NamedTuple):
    """The maximum a posteriori state among the candidates."""

    center: jnp.ndarray  # (2,) float32 (x, y) px
    size: jnp.ndarray  # (2,) float32 (w, h) px
    scale: jnp.ndarray  # (2,) float32 (s_x, s_y) relative to the previous size
    log_posterior: jnp.ndarray  # () float32 (C(X) - size cost) / temperature + log motion prior
    likelihood: jnp.ndarray  # () float32 C(X): confidence summed over the estimated box


def motion_model(history, count, *, floor, zero_mean: bool = False):
    """Mean and spread of the recent per-frame state changes.

    Args:
      history: (L, 4) float ``[cx, cy, w, h]`` of the last L frames, oldest first; only the last
        ``count`` rows are valid.
      count: () int number of valid rows (0..L).
      floor: (4,) float minimum standard deviation of ``(du_x, du_y, ds_x, ds_y)`` (added in
        quadrature to the measured spread, so a steady track still allows some motion).
      zero_mean: static; True: a zero-mean Gaussian on the change whose spread is the measured
        root mean square (no constant-velocity extrapolation); False: mean and variance fitted.
    Returns:
      :class:`Motion`; with fewer than 2 valid rows the mean is 0 and the std is ``floor``.
    """
    history = jnp.asarray(history, jnp.float32)
    floor = jnp.asarray(floor, jnp.float32)
    if history.ndim != 2 or history.shape[1] != 4:
        raise ValueError(f"motion_model: history must be (L, 4), got {history.shape}")
    length = history.shape[0]
    du = history[1:, :2] - history[:-1, :2]
    ds = history[1:, 2:] / jnp.maximum(history[:-1, 2:], 1e-6) - 1.0
    change = jnp.concatenate([du, ds], axis=1)  # (L - 1, 4)
    valid = (jnp.arange(length - 1) >= length - count)[:, None]
    n = jnp.sum(valid)
    denom = jnp.maximum(n, 1).astype(jnp.float32)
    mean = jnp.sum(jnp.where(valid, change, 0.0), axis=0) / denom
    if zero_mean:
        mean = jnp.zeros_like(mean)
    var = jnp.sum(jnp.where(valid, (change - mean) ** 2, 0.0), axis=0) / denom
    return Motion(mean=mean, std=jnp.sqrt(var + floor**2))


def candidate_boxes(centers, sizes):
    """Pixel rectangles ``(x0, y0, x1, y1)`` of every center x size pair.

    Args:
      centers: (M, 2) float (x, y) px; sizes: (S, 2) float (w, h) px.
    Returns:
      four (M, S) int32 arrays (half-open pixel ranges, see the module docstring).
    """
    c = jnp.asarray(centers, jnp.float32)[:, None, :]
    s = jnp.asarray(sizes, jnp.float32)[None, :, :]
    lo = jnp.ceil(c - s / 2).astype(jnp.int32)
    hi = jnp.ceil(c + s / 2).astype(jnp.int32)
    return lo[..., 0], lo[..., 1], hi[..., 0], hi[..., 1]


def map_search(confidence, *, prev_center, prev_size, centers, scales, motion: Motion, temperature,
               size_cost=(0.0, 0.0)) -> SearchResult:
    """Maximum a posteriori center and per-axis scale (5.9).

    Candidates are every ``centers[m]`` with every size ``prev_size * (scales[i], scales[j])``.
    Log posterior ``(C(X) - size_cost . (w, h)) / temperature - 0.5 * sum(((X - X_prev - mean) /
    std)^2)`` with the change
    ``X - X_prev = (center - prev_center, scale - 1)``. Ties go to the first candidate (centers
    major, then s_x, then s_y).

    Args:
      confidence: (H, W) float confidence map (5.8), window px.
      prev_center: (2,) float previous (x, y) center, px of the same window.
      prev_size: (2,) float previous (w, h), px.
      centers: (M, 2) float candidate centers, px.
      scales: static sequence of S scale factors per axis (e.g. 0.9 ... 1.1).
      motion: :class:`Motion` in the window's px.
      temperature: () float > 0, confidence units; may be traced.
      size_cost: (2,) float confidence per px of box width and height subtracted from C(X) (a
        linear size term; 0 by default).
    Returns:
      :class:`SearchResult`.
    """
    confidence = jnp.asarray(confidence, jnp.float32)
    if confidence.ndim != 2:
        raise ValueError(f"map_search: confidence must be (H, W), got {confidence.shape}")
    centers = jnp.asarray(centers, jnp.float32)
    prev_center = jnp.asarray(prev_center, jnp.float32)
    prev_size = jnp.asarray(prev_size, jnp.float32)
    sx, sy = jnp.meshgrid(jnp.asarray(scales, jnp.float32), jnp.asarray(scales, jnp.float32), indexing="ij")
    pairs = jnp.stack([sx.reshape(-1), sy.reshape(-1)], axis=1)  # (S^2, 2)
    sizes = pairs * prev_size
    ii = integral_image(confidence)
    likelihood = box_sums(ii, *candidate_boxes(centers, sizes))  # (M, S^2)
    zc = (centers - prev_center - motion.mean[:2]) / motion.std[:2]  # (M, 2)
    zs = (pairs - 1.0 - motion.mean[2:]) / motion.std[2:]  # (S^2, 2)
    log_prior = -0.5 * (jnp.sum(zc**2, axis=1)[:, None] + jnp.sum(zs**2, axis=1)[None, :])
    cost = jnp.sum(sizes * jnp.asarray(size_cost, jnp.float32), axis=1)  # (S^2,)
    posterior = (likelihood - cost[None, :]) / temperature + log_prior
    flat = jnp.argmax(posterior)
    m, s = jnp.divmod(flat, pairs.shape[0])
    return SearchResult(
        center=centers[m],
        size=sizes[s],
        scale=pairs[s],
        log_posterior=posterior.reshape(-1)[flat],
        likelihood=likelihood[m, s],
    )


__all__ = ["Motion", "SearchResult", "candidate_boxes", "map_search", "motion_model"]
