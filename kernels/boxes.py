"""Axis-aligned box geometry, in the one convention of the whole package.

A box is (..., 4) float ``[x, y, w, h]`` in 0-based pixel coordinates with pixel centers at
integer coordinates (OpenCV's): pixel ``i`` covers ``[i - 0.5, i + 0.5]``, the box covers
``[x - 0.5, x + w - 0.5] x [y - 0.5, y + h - 0.5]``, so an integer box holds the pixels
``x .. x + w - 1`` (as ``cv::Rect``), its center is ``x + (w - 1) / 2``, and ``[0, 0, W, H]`` is
the whole ``W x H`` image. Boxes in the pixels of a resampled window follow the same convention.

A window is an image box ``wbox`` resampled to ``out_hw = (oh, ow)`` pixels: window pixel
``j`` has its center at image ``x - 0.5 + (j + 0.5) * w / ow`` (as ``cv2.resize``), so a point
maps by :func:`points_to_image` / :func:`points_to_window` and a box's extent by
:func:`to_image` / :func:`to_window` (scale and shift the covered region).

The order of operations is part of the contract: where two algebraically equal expressions
exist, the one written here is kept (e.g. :func:`center` computes ``x + w / 2 - 0.5``, not
``x + (w - 1) / 2``), because float32 rounds them differently and tracking amplifies a last-bit
difference into different boxes.
"""
from __future__ import annotations

import jax.numpy as jnp

from jvtrack.kernels.materialize import materialize


def center(box):
    """(..., 2) float ``(cx, cy)``: the center ``x + (w - 1) / 2`` of (..., 4) boxes."""
    box = jnp.asarray(box, jnp.float32)
    return box[..., :2] + box[..., 2:] / 2.0 - 0.5


def from_center(center_xy, size):
    """(..., 4) box of center (..., 2) ``(cx, cy)`` and size (..., 2) ``(w, h)``: the inverse of
    :func:`center`."""
    center_xy = jnp.asarray(center_xy, jnp.float32)
    size = jnp.broadcast_to(jnp.asarray(size, jnp.float32), center_xy.shape)
    return jnp.concatenate([center_xy - size / 2.0 + 0.5, size], axis=-1)


def scale(box, factor):
    """(4,) box scaled about its center by ``factor`` (() or per-axis (2,) ``(fx, fy)``)."""
    box = jnp.asarray(box, jnp.float32)
    c = box[:2] + box[2:] / 2.0  # the center + 0.5: the offset cancels in c - wh / 2
    wh = box[2:] * factor
    return jnp.concatenate([c - wh / 2.0, wh])


def image_box(image_hw):
    """(4,) float32 ``[0, 0, W, H]``: the whole image of ``image_hw = (H, W)``."""
    hw = jnp.asarray(image_hw, jnp.float32)
    return jnp.stack([0.0, 0.0, hw[1], hw[0]]).astype(jnp.float32)


def _window_scale(wbox, out_hw):
    """(2,) image px per window px, (x, y)."""
    return wbox[2:] / jnp.asarray([out_hw[1], out_hw[0]], jnp.float32)


def points_to_image(points, wbox, *, out_hw):
    """(N, 2) ``(x, y)`` window-pixel coordinates of the window ``wbox`` (4,) resampled to
    static ``out_hw = (oh, ow)`` pixels -> (N, 2) float32 image coordinates."""
    wbox = jnp.asarray(wbox, jnp.float32)
    return wbox[:2] - 0.5 + (jnp.asarray(points, jnp.float32) + 0.5) * _window_scale(wbox, out_hw)


def points_to_window(points, wbox, *, out_hw):
    """The inverse of :func:`points_to_image`: (N, 2) image -> window-pixel coordinates."""
    wbox = jnp.asarray(wbox, jnp.float32)
    return (jnp.asarray(points, jnp.float32) - wbox[:2] + 0.5) / _window_scale(wbox, out_hw) - 0.5


def sample_centers(wbox, *, out_hw):
    """Image coordinates of the window's pixel centers: ``(ys (oh,), xs (ow,))`` float32 (the
    per-axis form of :func:`points_to_image` of every window pixel)."""
    wbox = jnp.asarray(wbox, jnp.float32)
    oh, ow = out_hw

    def axis(start, length, n):
        return start - 0.5 + (jnp.arange(n, dtype=jnp.float32) + 0.5) * (length / n)

    return axis(wbox[1], wbox[3], oh), axis(wbox[0], wbox[2], ow)


def to_window(box, wbox, *, out_hw):
    """(4,) image box -> (4,) box in the pixels of the window ``wbox`` resampled to static
    ``out_hw = (oh, ow)`` (the covered region scaled and shifted; not rounded)."""
    box = jnp.asarray(box, jnp.float32)
    wbox = jnp.asarray(wbox, jnp.float32)
    s = jnp.asarray([out_hw[1], out_hw[0]], jnp.float32) / wbox[2:]
    return jnp.concatenate([(box[:2] - wbox[:2]) * s, box[2:] * s])


def to_image(box, wbox, *, out_hw):
    """The inverse of :func:`to_window`: (4,) window-px box -> (4,) image box."""
    box = jnp.asarray(box, jnp.float32)
    wbox = jnp.asarray(wbox, jnp.float32)
    s = _window_scale(wbox, out_hw)
    return jnp.concatenate([wbox[:2] + box[:2] * s, box[2:] * s])


def mask(box, *, shape):
    """(h, w) bool: the pixels of a grid of static ``shape = (h, w)`` whose center lies in the
    region ``[x - 0.5, x + w - 0.5) x [y - 0.5, y + h - 0.5)`` of the (4,) ``box`` (computed as
    ``x <= j + 0.5 < x + w``)."""
    def spans(box):
        cx = jnp.arange(shape[1], dtype=jnp.float32) + 0.5
        cy = jnp.arange(shape[0], dtype=jnp.float32) + 0.5
        return ((cy >= box[1]) & (cy < box[1] + box[3]), (cx >= box[0]) & (cx < box[0] + box[2]))

    # computed once: the arithmetic that made ``box`` would otherwise be redone per pixel
    in_y, in_x = materialize(spans, jnp.asarray(box, jnp.float32))
    return in_y[:, None] & in_x[None, :]


__all__ = ["center", "from_center", "image_box", "mask", "points_to_image", "points_to_window",
           "sample_centers", "scale", "to_image", "to_window"]
