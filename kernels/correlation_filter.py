"""A multi-channel discriminative correlation filter on gradient-orientation features.

The linear filter of MOSSE / DSST (Bolme et al. 2010, Danelljan et al. 2014) in the Fourier
domain, over the channels of :func:`features` (gray level and soft-binned unsigned gradient
orientations, HOG-like at full resolution): per channel ``c`` the numerator ``A_c = G conj(X_c)``
and one shared denominator ``B = sum_c X_c conj(X_c)``, with ``G`` the transform of a Gaussian
label peaked on the target; both are running means over frames (:func:`blend`), and a window's
response is ``real(IFFT(sum_c A_c Z_c / (B + lambda)))``. Real transforms (``rfft2``) halve the
work; ``lambda`` is relative to the mean of ``B`` so that the filter does not depend on the
features' scale.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from jvtrack.kernels.filters import separable_filter


class Filter(NamedTuple):
    """Filter state in the Fourier domain (``rfft2`` layout, M = W // 2 + 1)."""

    numerator: jnp.ndarray  # (C, H, M) complex64 sum over frames of G conj(X_c)
    denominator: jnp.ndarray  # (H, M) float32 sum over frames of sum_c |X_c|^2


def features(rgb, *, orientations: int = 6, cell: int = 4):
    """(1 + orientations, H, W) float32 features of a (3, H, W) RGB window in [0, 255].

    Channel 0 is the gray level (channel mean / 255) less its mean over the window; the others
    are the gradient magnitude (central differences of the gray level) soft-assigned to
    ``orientations`` unsigned orientation bins in [0, pi) (linear between the two nearest bin
    centres) and summed over a ``cell x cell`` box (``cell`` odd or even, centred), each pixel
    divided by the window's mean gradient magnitude so that contrast does not scale them.
    Multiplied by a Hann window (the cosine window of MOSSE), which tapers the borders that
    the transform wraps around.
    """
    gray = jnp.mean(jnp.asarray(rgb, jnp.float32), axis=0) / 255.0
    h, w = gray.shape
    padded = jnp.pad(gray, 1, mode="edge")
    gx = 0.5 * (padded[1:-1, 2:] - padded[1:-1, :-2])
    gy = 0.5 * (padded[2:, 1:-1] - padded[:-2, 1:-1])
    magnitude = jnp.sqrt(gx * gx + gy * gy)
    position = (jnp.arctan2(gy, gx) % np.pi) / np.pi * orientations - 0.5  # bin centres at k
    lower = jnp.floor(position)
    upper_share = position - lower
    bins = jnp.arange(orientations, dtype=jnp.float32)[:, None, None]
    share = (jnp.where(bins == lower % orientations, 1.0 - upper_share, 0.0)
             + jnp.where(bins == (lower + 1) % orientations, upper_share, 0.0))
    channels = share * magnitude / jnp.maximum(jnp.mean(magnitude), 1e-6)
    taps = jnp.ones((2 * (cell // 2) + 1,), jnp.float32)
    pooled = separable_filter(jnp.moveaxis(channels, 0, -1), taps, border="constant")
    stack = jnp.concatenate([(gray - jnp.mean(gray))[None], jnp.moveaxis(pooled, -1, 0) / cell],
                            axis=0)
    hann = np.outer(np.hanning(h + 2)[1:-1], np.hanning(w + 2)[1:-1]).astype(np.float32)
    return stack * hann


def gaussian_label(center, *, shape, sigma):
    """(H, W) float32 Gaussian ``exp(-|p - center|^2 / (2 sigma^2))`` of the pixel centres
    ``p`` (x, y), ``center`` (2,) float (x, y) px, ``sigma`` () float px."""
    h, w = shape
    x = jnp.arange(w, dtype=jnp.float32) - center[0]
    y = jnp.arange(h, dtype=jnp.float32) - center[1]
    return jnp.exp(-(y[:, None] ** 2 + x[None, :] ** 2) / (2.0 * sigma**2))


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
    the target's centre lies (where the label peaked in training). ``regularization`` () float:
    lambda as a fraction of the mean of the denominator."""
    z = jnp.fft.rfft2(feats)
    den = filt.denominator + regularization * jnp.mean(filt.denominator)
    return jnp.fft.irfft2(jnp.sum(filt.numerator * z, axis=0) / den, s=feats.shape[-2:])
