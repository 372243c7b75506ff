"""Posterior state search: scale per axis and center under a Gaussian motion model (5.9).

The state is ``(s_x, s_y, u_x, u_y)``. The observation model scores a candidate box by its
surround contrast ``C(X)`` on the confidence map (:func:`surround_contrast`: mean confidence in
the box less the mean in the ring around it, from integral images), as a Gibbs likelihood
``p(Y | X) ~ exp(C(X) / temperature)`` (the text's ``p(Y | X) ~ C(X)`` read as a
log-likelihood). A sum of the map over the box would favor the biggest box wherever the map is
positive; the contrast of a box fitting a region of uniform confidence is the largest. The
motion model is a Gaussian on the change of the state from the previous frame,
``(du_x, du_y, ds_x, ds_y)`` with ``ds = s - 1``, whose mean and diagonal covariance come from
the recent track (:func:`motion_model`). The estimate is the arg max of their product over a
fixed set of candidate centers and per-axis scales, optionally times likelihoods of the center
and of the scale from further observations (the vote tracker: its center votes, its
correlation filter).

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
    log_posterior: jnp.ndarray  # () float32 C(X) / temperature + log motion prior
    likelihood: jnp.ndarray  # () float32 C(X): surround contrast of the estimated box (times core)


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


def surround_contrast(confidence, valid, centers, sizes, *, surround):
    """Mean confidence inside each box less the mean in the ring around it.

    The ring lies between the box and the box of ``surround`` times its size per axis, same
    center; means are over the pixels of the ``valid`` rectangle only (a part outside the image
    or the map says nothing). A box of uniform density on a background of another density
    scores their difference when it fits the target, less when it is smaller (target pixels fall
    into the ring) or bigger (background pixels dilute the inside), so, unlike the box sum, the
    score has its maximum at the target's size; no size is favored by having more pixels, and
    scaling the map by a positive factor does not move the maximum.

    Args:
      confidence: (H, W) float map.
      valid: (4,) int ``[x0, y0, x1, y1]`` half-open pixel rectangle of the pixels that count
        (e.g. :func:`valid_rectangle` of an in-image mask).
      centers: (M, 2) float (x, y) px; sizes: (S, 2) float (w, h) px.
      surround: static float > 1, outer size of the ring / box size.
    Returns:
      (M, S) float32; an empty box or ring counts as mean 0.
    """
    conf = jnp.asarray(confidence, jnp.float32)
    v = jnp.asarray(valid, jnp.int32)
    ys, xs = jnp.arange(conf.shape[0]), jnp.arange(conf.shape[1])
    inside = ((ys >= v[1]) & (ys < v[3]))[:, None] & ((xs >= v[0]) & (xs < v[2]))[None, :]
    ii = integral_image(jnp.where(inside, conf, 0.0))
    sizes = jnp.asarray(sizes, jnp.float32)

    def sum_count(x0, y0, x1, y1):
        nx = jnp.maximum(jnp.minimum(x1, v[2]) - jnp.maximum(x0, v[0]), 0)
        ny = jnp.maximum(jnp.minimum(y1, v[3]) - jnp.maximum(y0, v[1]), 0)
        return box_sums(ii, x0, y0, x1, y1), (nx * ny).astype(jnp.float32)

    s_in, n_in = sum_count(*candidate_boxes(centers, sizes))
    s_out, n_out = sum_count(*candidate_boxes(centers, sizes * surround))
    s_out, n_out = s_out - s_in, n_out - n_in
    mean = lambda s, n: jnp.where(n > 0.5, s / jnp.maximum(n, 1.0), 0.0)
    return mean(s_in, n_in) - mean(s_out, n_out)


def valid_rectangle(mask):
    """(4,) int32 ``[x0, y0, x1, y1]``: the half-open bounding rectangle of a (H, W) bool mask
    (the mask itself when it is a rectangle, as the in-image part of a crop); all 0 when empty."""
    mask = jnp.asarray(mask, bool)
    if mask.ndim != 2:
        raise ValueError(f"valid_rectangle: mask must be (H, W), got {mask.shape}")
    cols, rows = jnp.any(mask, axis=0), jnp.any(mask, axis=1)
    first = lambda a: jnp.argmax(a)
    last = lambda a: a.shape[0] - jnp.argmax(a[::-1])
    empty = ~jnp.any(mask)
    rect = jnp.stack([first(cols), first(rows), last(cols), last(rows)]).astype(jnp.int32)
    return jnp.where(empty, 0, rect)


def map_search(
    confidence,
    *,
    valid,
    prev_center,
    prev_size,
    centers,
    scales,
    motion: Motion,
    temperature,
    core=(1.0, 1.0),
    surround: float = 2.0**0.5,
    center_log_likelihood=None,
    scale_log_likelihood=None,
) -> SearchResult:
    """Maximum a posteriori center and per-axis scale (5.9).

    Candidates are every ``centers[m]`` with every size ``prev_size * (scales[i], scales[j])``.
    The likelihood of a candidate is :func:`surround_contrast` ``C(X)`` of the box ``core`` times
    its size (the part of the box that the map covers, as measured on the first frame; 1: the
    whole box). Log posterior ``C(X) / temperature + L(center) - 0.5 * sum(((X - X_prev - mean) /
    std)^2)`` with the change ``X - X_prev = (center - prev_center, scale - 1)`` and ``L`` the
    optional ``center_log_likelihood`` of a second, independent observation of the center (0 when
    None), and likewise ``+ L_s(scale)`` for an optional ``scale_log_likelihood``. Ties go to
    the first candidate (centers major, then s_x, then s_y).

    Args:
      confidence: (H, W) float confidence map (5.8), window px.
      valid: (4,) int ``[x0, y0, x1, y1]`` rectangle of the pixels that count (in the image).
      prev_center: (2,) float previous (x, y) center, px of the same window.
      prev_size: (2,) float previous (w, h), px.
      centers: (M, 2) float candidate centers, px.
      scales: static sequence of S scale factors per axis (e.g. 0.9 ... 1.1).
      motion: :class:`Motion` in the window's px.
      temperature: () float > 0, contrast units; may be traced.
      core: (2,) float > 0 size of the scored box / size of the candidate, per axis.
      surround: static float > 1, see :func:`surround_contrast`.
      center_log_likelihood: optional (M,) float log-likelihood of each candidate center (e.g. of
        the center votes, 5.3-5.6); may be traced.
      scale_log_likelihood: optional (S, S) float log-likelihood of each per-axis scale pair
        ``[i (s_x), j (s_y)]`` from a second observation of the scale (e.g. the vote tracker's
        correlation filter); may be traced.
    Returns:
      :class:`SearchResult`.
    """
    confidence = jnp.asarray(confidence, jnp.float32)
    if confidence.ndim != 2:
        raise ValueError(f"map_search: confidence must be (H, W), got {confidence.shape}")
    if jnp.shape(valid) != (4,):
        raise ValueError(
            f"map_search: valid must be a (4,) rectangle, got shape {jnp.shape(valid)}"
        )
    centers = jnp.asarray(centers, jnp.float32)
    if center_log_likelihood is not None and jnp.shape(center_log_likelihood) != centers.shape[:1]:
        raise ValueError(
            f"map_search: center_log_likelihood must be ({centers.shape[0]},), "
            f"got shape {jnp.shape(center_log_likelihood)}"
        )
    num_scales = len(scales)
    if scale_log_likelihood is not None and jnp.shape(scale_log_likelihood) != (num_scales,) * 2:
        raise ValueError(
            f"map_search: scale_log_likelihood must be ({num_scales}, {num_scales}), "
            f"got shape {jnp.shape(scale_log_likelihood)}"
        )
    prev_center = jnp.asarray(prev_center, jnp.float32)
    prev_size = jnp.asarray(prev_size, jnp.float32)
    sx, sy = jnp.meshgrid(
        jnp.asarray(scales, jnp.float32), jnp.asarray(scales, jnp.float32), indexing="ij"
    )
    pairs = jnp.stack([sx.reshape(-1), sy.reshape(-1)], axis=1)  # (S^2, 2)
    sizes = pairs * prev_size
    scored = sizes * jnp.asarray(core, jnp.float32)
    likelihood = surround_contrast(confidence, valid, centers, scored, surround=surround)
    # (M, S^2)
    zc = (centers - prev_center - motion.mean[:2]) / motion.std[:2]  # (M, 2)
    zs = (pairs - 1.0 - motion.mean[2:]) / motion.std[2:]  # (S^2, 2)
    log_prior = -0.5 * (jnp.sum(zc**2, axis=1)[:, None] + jnp.sum(zs**2, axis=1)[None, :])
    posterior = likelihood / temperature + log_prior
    if center_log_likelihood is not None:
        posterior = posterior + jnp.asarray(center_log_likelihood, jnp.float32)[:, None]
    if scale_log_likelihood is not None:
        posterior = posterior + jnp.asarray(scale_log_likelihood, jnp.float32).reshape(1, -1)
    flat = jnp.argmax(posterior)
    m, s = jnp.divmod(flat, pairs.shape[0])
    return SearchResult(
        center=centers[m],
        size=sizes[s],
        scale=pairs[s],
        log_posterior=posterior.reshape(-1)[flat],
        likelihood=likelihood[m, s],
    )


__all__ = [
    "Motion",
    "SearchResult",
    "candidate_boxes",
    "map_search",
    "motion_model",
    "surround_contrast",
    "valid_rectangle",
]
