"""Binary morphology with a square structuring element (as ``cv2.erode`` / ``cv2.dilate``).

Pixels outside the array are neutral: they never erode a pixel and never dilate into one
(OpenCV's default border for these operations). The anchor is the element's centre,
``size // 2``, as in OpenCV.
"""
from __future__ import annotations

import jax.numpy as jnp
from jax import lax


def _window_reduce(mask, size, *, init, op):
    if mask.ndim != 2:
        raise ValueError(f"morphology expects a (H, W) mask, got shape {mask.shape}")
    if size < 1:
        raise ValueError(f"structuring element size must be >= 1, got {size}")
    lo, hi = size // 2, size - 1 - size // 2
    x = jnp.asarray(mask, jnp.bool_).astype(jnp.uint8)
    out = lax.reduce_window(
        x, jnp.uint8(init), op, (size, size), (1, 1), ((lo, hi), (lo, hi))
    )
    return out.astype(jnp.bool_)


def erode(mask, *, size):
    """Erosion: (H, W) bool -> (H, W) bool, True where the whole size x size square is True."""
    return _window_reduce(mask, size, init=1, op=lax.min)


def dilate(mask, *, size):
    """Dilation: (H, W) bool -> (H, W) bool, True where any pixel of the square is True."""
    return _window_reduce(mask, size, init=0, op=lax.max)


def opening(mask, *, size):
    """Erosion then dilation (removes specks and thin parts): (H, W) bool -> (H, W) bool."""
    return dilate(erode(mask, size=size), size=size)


def closing(mask, *, size):
    """Dilation then erosion (fills small holes and gaps): (H, W) bool -> (H, W) bool."""
    return erode(dilate(mask, size=size), size=size)
