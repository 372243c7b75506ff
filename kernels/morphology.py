"""Binary morphology with a square structuring element (as ``cv2.erode`` / ``cv2.dilate``).

Pixels outside the array are neutral: they never erode a pixel and never dilate into one
(OpenCV's default border for these operations). The anchor is the element's center,
``size // 2``, as in OpenCV.
"""
from __future__ import annotations

import jax.numpy as jnp
from jax import lax


def _window_reduce(mask, size, *, fill, op):
    """Separable square-window reduction: a row then a column ``lax.reduce_window`` on uint8,
    padded with the neutral ``fill``. Inside a larger jitted function this beats chains of
    shifted slices, which XLA:CPU fuses into each other and recomputes per pixel (as in the
    color tracker's step, where opening + closing follow a back-projection)."""
    mask = jnp.asarray(mask, jnp.bool_)
    if mask.ndim != 2:
        raise ValueError(f"morphology expects a (H, W) mask, got shape {mask.shape}")
    if size < 1:
        raise ValueError(f"structuring element size must be >= 1, got {size}")
    lo, hi = size // 2, size - 1 - size // 2
    reducer = lax.min if op == "and" else lax.max
    x = mask.astype(jnp.uint8)
    x = lax.reduce_window(x, jnp.uint8(fill), reducer, (1, size), (1, 1), ((0, 0), (lo, hi)))
    x = lax.reduce_window(x, jnp.uint8(fill), reducer, (size, 1), (1, 1), ((lo, hi), (0, 0)))
    return x.astype(jnp.bool_)


def erode(mask, *, size):
    """Erosion: (H, W) bool -> (H, W) bool, True where the whole size x size square is True."""
    return _window_reduce(mask, size, fill=True, op="and")


def dilate(mask, *, size):
    """Dilation: (H, W) bool -> (H, W) bool, True where any pixel of the square is True."""
    return _window_reduce(mask, size, fill=False, op="or")


def opening(mask, *, size):
    """Erosion then dilation (removes specks and thin parts): (H, W) bool -> (H, W) bool."""
    return dilate(erode(mask, size=size), size=size)


def closing(mask, *, size):
    """Dilation then erosion (fills small holes and gaps): (H, W) bool -> (H, W) bool."""
    return erode(dilate(mask, size=size), size=size)
