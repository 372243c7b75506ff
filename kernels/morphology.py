"""Binary morphology with a square structuring element (as ``cv2.erode`` / ``cv2.dilate``).

Pixels outside the array are neutral: they never erode a pixel and never dilate into one
(OpenCV's default border for these operations). The anchor is the element's centre,
``size // 2``, as in OpenCV.
"""
from __future__ import annotations

import functools

import jax.numpy as jnp


def _window_reduce(mask, size, *, fill, op):
    """Separable square-window reduction: a row pass then a column pass of shifted slices
    (elementwise ops that XLA fuses; faster on CPU than ``lax.reduce_window``)."""
    mask = jnp.asarray(mask, jnp.bool_)
    if mask.ndim != 2:
        raise ValueError(f"morphology expects a (H, W) mask, got shape {mask.shape}")
    if size < 1:
        raise ValueError(f"structuring element size must be >= 1, got {size}")
    lo, hi = size // 2, size - 1 - size // 2
    h, w = mask.shape
    p = jnp.pad(mask, ((0, 0), (lo, hi)), constant_values=fill)
    x = functools.reduce(op, [p[:, k:k + w] for k in range(size)])
    p = jnp.pad(x, ((lo, hi), (0, 0)), constant_values=fill)
    return functools.reduce(op, [p[k:k + h] for k in range(size)])


def erode(mask, *, size):
    """Erosion: (H, W) bool -> (H, W) bool, True where the whole size x size square is True."""
    return _window_reduce(mask, size, fill=True, op=jnp.logical_and)


def dilate(mask, *, size):
    """Dilation: (H, W) bool -> (H, W) bool, True where any pixel of the square is True."""
    return _window_reduce(mask, size, fill=False, op=jnp.logical_or)


def opening(mask, *, size):
    """Erosion then dilation (removes specks and thin parts): (H, W) bool -> (H, W) bool."""
    return dilate(erode(mask, size=size), size=size)


def closing(mask, *, size):
    """Dilation then erosion (fills small holes and gaps): (H, W) bool -> (H, W) bool."""
    return erode(dilate(mask, size=size), size=size)
