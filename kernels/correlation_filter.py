"""A multi-channel discriminative correlation filter on gradient-orientation features.

The linear filter of MOSSE / DSST (Bolme et al. 2010, Danelljan et al. 2014) in the Fourier
domain, over the channels of :func:`features` (gray level and rectified projections of the
unsigned gradient orientation, on HOG's cells of a few px): per channel ``c`` the numerator
``A_c = G conj(X_c)`` and one shared denominator ``B = sum_c X_c conj(X_c)``, with ``G`` the
transform of a Gaussian label peaked on the target
(:func:`jvtrack.kernels.filters.gaussian_window`); both are running means over frames
(:func:`blend`), and a window's response is ``real(IFFT(sum_c A_c Z_c / (B + lambda)))``. Real
transforms (``rfft2``) halve the work; ``lambda`` is relative to the mean of ``B`` so that the
filter does not depend on the features' scale.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from jvtrack.kernels import filters, hough


class Filter(NamedTuple):
    """Filter state in the Fourier domain (``rfft2`` layout, M = W // 2 + 1)."""

    numerator: jnp.ndarray  # (C, H, M) complex64 sum over frames of G conj(X_c)
    denominator: jnp.ndarray  # (H, M) float32 sum over frames of sum_c |X_c|^2


def features(rgb, *, orientations: int = 6, cell: int = 4):
    """(1 + orientations, H // cell, W // cell) float32 features of a (3, H, W) RGB window in
    [0, 255], on cells of ``cell x cell`` px (HOG's and KCF's cells; H and W multiples of it).

    Channel 0 is the cell's mean gray level (channel mean / 255) less the window's mean. The
    others encode the unsigned gradient orientation (central differences of the gray level)
    without an arctangent: with the doubled-angle vector ``m (cos 2 theta, sin 2 theta)`` of a
    gradient of magnitude ``m`` and direction ``theta``, channel ``k`` is its rectified
    projection ``m max(cos(2 (theta - k pi / orientations)), 0)`` (a smooth assignment to the
    orientations within 45 degrees), the cell's mean, divided by the window's mean gradient
    magnitude so that contrast does not scale them. Multiplied by a Hann window (the cosine
    window of MOSSE), which tapers the borders that the transform wraps around. Cell ``(i, j)``
    covers window px ``[cell * j, cell * (j + 1))`` in x: its center is at
    ``cell * j + (cell - 1) / 2``.
    """
    gray = jnp.mean(jnp.asarray(rgb, jnp.float32), axis=0) / 255.0
    h, w = gray.shape
    if h % cell or w % cell:
        raise ValueError(f"features: the window {h}x{w} must be a multiple of the cell {cell}")
    padded = jnp.pad(gray, 1, mode="edge")
    gx = 0.5 * (padded[1:-1, 2:] - padded[1:-1, :-2])
    gy = 0.5 * (padded[2:, 1:-1] - padded[:-2, 1:-1])
    magnitude = jnp.sqrt(gx * gx + gy * gy)
    inverse = 1.0 / jnp.maximum(magnitude, 1e-12)
    cos2, sin2 = (gx * gx - gy * gy) * inverse, 2.0 * gx * gy * inverse  # m cos 2t, m sin 2t
    phi = 2.0 * np.pi * np.arange(orientations) / orientations
    directions = jnp.asarray(np.stack([np.cos(phi), np.sin(phi)], axis=1), jnp.float32)
    channels = jnp.maximum(directions[:, 0, None, None] * cos2 + directions[:, 1, None, None]
                           * sin2, 0.0) / jnp.maximum(jnp.mean(magnitude), 1e-6)
    stack = jnp.concatenate([(gray - jnp.mean(gray))[None], channels], axis=0)
    # cell means as two matrix products over the last axis: XLA:CPU runs a matmul faster than
    # the strided reduction of a reshaped mean
    cols = jnp.asarray(np.kron(np.eye(w // cell), np.full((cell, 1), 1.0 / cell)), jnp.float32)
    rows = jnp.asarray(np.kron(np.eye(h // cell), np.full((cell, 1), 1.0 / cell)), jnp.float32)
    c = stack.shape[0]
    pooled = (stack.reshape(c * h, w) @ cols).reshape(c, h, w // cell).transpose(0, 2, 1)
    pooled = (pooled.reshape(c * (w // cell), h) @ rows).reshape(c, w // cell, h // cell)
    pooled = pooled.transpose(0, 2, 1)
    hann = np.outer(np.hanning(h // cell + 2)[1:-1], np.hanning(w // cell + 2)[1:-1])
    return pooled * hann.astype(np.float32)


def to_cells(points, *, cell: int = 4):
    """(..., 2) window px (x, y) -> the same points in cell units of :func:`features`."""
    return (jnp.asarray(points, jnp.float32) - (cell - 1) / 2.0) / cell


def from_cells(points, *, cell: int = 4):
    """(..., 2) points in cell units of :func:`features` -> window px (x, y): the inverse of
    :func:`to_cells`."""
    return cell * jnp.asarray(points, jnp.float32) + (cell - 1) / 2.0


def sample(response, points):
    """(M,) bilinear samples of a (h, w) map at (M, 2) (x, y) points in its units, clamped to
    the map."""
    h, w = response.shape
    x = jnp.clip(points[:, 0], 0.0, w - 1.0)
    y = jnp.clip(points[:, 1], 0.0, h - 1.0)
    x0 = jnp.minimum(jnp.floor(x), w - 2).astype(jnp.int32)
    y0 = jnp.minimum(jnp.floor(y), h - 2).astype(jnp.int32)
    fx, fy = x - x0, y - y0
    top = (1 - fx) * response[y0, x0] + fx * response[y0, x0 + 1]
    bottom = (1 - fx) * response[y0 + 1, x0] + fx * response[y0 + 1, x0 + 1]
    return (1 - fy) * top + fy * bottom


def refined_peak(response) -> hough.VotePeak:
    """The arg max of a (h, w) response, refined per axis by the vertex of the parabola through
    it and its two neighbours (taken cyclically, as the transform wraps), within half a cell;
    its score is the response at the arg max."""
    peak = hough.peak(response)
    x, y = peak.center.astype(jnp.int32)
    h, w = response.shape

    def offset(left, mid, right):
        curvature = left - 2.0 * mid + right
        shift = 0.5 * (left - right) / jnp.where(curvature < 0, curvature, -1.0)
        return jnp.clip(jnp.where(curvature < 0, shift, 0.0), -0.5, 0.5)

    dx = offset(response[y, (x - 1) % w], peak.score, response[y, (x + 1) % w])
    dy = offset(response[(y - 1) % h, x], peak.score, response[(y + 1) % h, x])
    return hough.VotePeak(center=peak.center + jnp.stack([dx, dy]), score=peak.score)


def train_at(feats, learn, center, *, sigma, cell: int = 4) -> Filter:
    """The filter of a window's (C, h, w) features (cells of ``cell`` px), its Gaussian label of
    ``sigma`` () cells peaked at the window-px (2,) ``center``, each cell's features weighted by
    its share of the (h * cell, w * cell) bool ``learn`` pixels (those to learn from)."""
    h, w = feats.shape[-2:]
    label = filters.gaussian_window(h, w, sigma_y=sigma, sigma_x=sigma,
                                    center=to_cells(center, cell=cell))
    share = learn.astype(jnp.float32).reshape(h, cell, w, cell).mean(axis=(1, 3))
    return train(feats * share, label)


def train(feats, label) -> Filter:
    """The filter of one window: (C, H, W) features, (H, W) label peaked on the target."""
    x = jnp.fft.rfft2(feats)
    g = jnp.fft.rfft2(label)
    return Filter(numerator=g[None] * jnp.conj(x),
                  denominator=jnp.sum(jnp.real(x * jnp.conj(x)), axis=0))


def blend(old: Filter, new: Filter, rate) -> Filter:
    """Running mean ``(1 - rate) * old + rate * new`` of numerator and denominator."""
    return Filter(numerator=(1.0 - rate) * old.numerator + rate * new.numerator,
                  denominator=(1.0 - rate) * old.denominator + rate * new.denominator)


def response(filt: Filter, feats, *, regularization):
    """(H, W) float32 response of the filter to a window's (C, H, W) features; it peaks where
    the target's center lies (where the label peaked in training). ``regularization`` () float:
    lambda as a fraction of the mean of the denominator."""
    z = jnp.fft.rfft2(feats)
    den = filt.denominator + regularization * jnp.mean(filt.denominator)
    return jnp.fft.irfft2(jnp.sum(filt.numerator * z, axis=0) / den, s=feats.shape[-2:])
