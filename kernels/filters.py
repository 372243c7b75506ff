"""Gaussian kernels, separable filtering and blur, and centered Gaussian weight windows."""
from __future__ import annotations

import jax.numpy as jnp


def gaussian_kernel1d(sigma, *, radius):
    """Normalized 1-D Gaussian taps ``exp(-k^2 / (2 sigma^2))`` for k = -radius..radius.

    Args:
      sigma: () float > 0 (px); may be traced.
      radius: static int >= 0.
    Returns:
      (2 * radius + 1,) float32 summing to 1 (as ``cv2.getGaussianKernel(2r+1, sigma)``).
    """
    k = jnp.arange(-radius, radius + 1, dtype=jnp.float32)
    g = jnp.exp(-(k * k) / (2.0 * jnp.asarray(sigma, jnp.float32) ** 2))
    return g / jnp.sum(g)


def gaussian_blur(x, *, sigma, radius=None):
    """Separable Gaussian blur with ``BORDER_REFLECT_101`` (as ``cv2.GaussianBlur``).

    Args:
      x: (H, W) or (H, W, C) float (or integer, converted to float32).
      sigma: () float > 0, px, same on both axes; may be traced when ``radius`` is given.
      radius: static int; default ``ceil(4 sigma)`` (needs a concrete sigma), i.e. OpenCV's
        kernel size ``8 sigma + 1`` for float images.
    Returns:
      x.shape float32.
    """
    x = jnp.asarray(x, jnp.float32)
    if x.ndim not in (2, 3):
        raise ValueError(f"gaussian_blur expects (H, W) or (H, W, C), got shape {x.shape}")
    if radius is None:
        radius = int(-(-4.0 * float(sigma) // 1))
    if radius >= min(x.shape[:2]):
        raise ValueError(f"blur radius {radius} must be smaller than the image size {x.shape[:2]}")
    return separable_filter(x, gaussian_kernel1d(sigma, radius=radius), border="reflect")


def separable_filter(x, taps, *, border):
    """Correlate ``x`` with ``taps`` along rows, then along columns (same output size).

    Args:
      x: (H, W) or (H, W, C) float.
      taps: (2r + 1,) float, centered (may be traced; r static through its shape).
      border: static; ``"reflect"`` (``BORDER_REFLECT_101``, as OpenCV's filters) or
        ``"constant"`` (zeros outside).
    Returns:
      x.shape float32.
    """
    if border not in ("reflect", "constant"):
        raise ValueError("separable_filter: border must be 'reflect' or 'constant', "
                         f"got {border!r}")
    x = jnp.asarray(x, jnp.float32)
    radius = (taps.shape[0] - 1) // 2
    h, w = x.shape[:2]
    extra = ((0, 0),) * (x.ndim - 2)
    p = jnp.pad(x, ((radius, radius), (0, 0)) + extra, mode=border)
    x = sum(taps[k] * p[k:k + h] for k in range(2 * radius + 1))
    p = jnp.pad(x, ((0, 0), (radius, radius)) + extra, mode=border)
    return sum(taps[k] * p[:, k:k + w] for k in range(2 * radius + 1))


def gaussian_window(h, w, *, sigma_y, sigma_x, center=None):
    """Unnormalized 2-D Gaussian in an h x w window (peak 1 at ``center``).

    Args:
      h, w: static ints.
      sigma_y, sigma_x: () float, px (may be traced).
      center: optional (2,) float (x, y) px of the peak (may be traced; default the window's
        center ``((w - 1) / 2, (h - 1) / 2)``).
    Returns:
      (h, w) float32 ``exp(-(dy^2 / (2 sy^2) + dx^2 / (2 sx^2)))``, dy = y - center_y.
    """
    cx, cy = ((w - 1) / 2.0, (h - 1) / 2.0) if center is None else (center[0], center[1])
    dy = jnp.arange(h, dtype=jnp.float32) - cy
    dx = jnp.arange(w, dtype=jnp.float32) - cx
    gy = jnp.exp(-(dy * dy) / (2.0 * jnp.asarray(sigma_y, jnp.float32) ** 2))
    gx = jnp.exp(-(dx * dx) / (2.0 * jnp.asarray(sigma_x, jnp.float32) ** 2))
    return gy[:, None] * gx[None, :]
