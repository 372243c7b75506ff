"""Axis-aligned crops resampled to a fixed size, and the maps between window and image pixels.

Convention (OpenCV's): pixel centres sit at integer coordinates, so a box ``[x, y, w, h]``
covers the continuous region ``[x - 0.5, x + w - 0.5] x [y - 0.5, y + h - 0.5]``, and the box
``[0, 0, W, H]`` is the whole image. Output pixel ``j`` of a window ``ow`` pixels wide has its
centre at image ``x - 0.5 + (j + 0.5) * w / ow`` (as ``cv2.resize`` with ``INTER_LINEAR``).
"""
from __future__ import annotations

import jax.numpy as jnp


def _sample_coords(start, length, n):
    """(n,) image coordinates of the centres of n output pixels spanning [start, start+length)."""
    j = jnp.arange(n, dtype=jnp.float32)
    return start - 0.5 + (j + 0.5) * (length / n)


def crop_resize(image, box, *, out_hw, image_hw=None):
    """Bilinear resampling of the window ``box`` of ``image`` into ``out_hw`` pixels.

    Samples outside the real image take the nearest edge pixel (``BORDER_REPLICATE``); the
    returned mask says which output pixels have their centre inside the real image.

    Args:
      image: (H, W, C) or (H, W) uint8 or float; may be zero-padded beyond ``image_hw``.
      box: (4,) float ``[x, y, w, h]`` in 0-based image px.
      out_hw: static ``(oh, ow)``.
      image_hw: (2,) int ``[h, w]`` real image size (default the array's ``H, W``).
    Returns:
      ``(crop, inside)``: (oh, ow[, C]) float32 in the image's units, and (oh, ow) bool.
    """
    image = jnp.asarray(image)
    if image.ndim not in (2, 3):
        raise ValueError(f"crop_resize: image must be (H, W) or (H, W, C), got {image.shape}")
    oh, ow = out_hw
    if image_hw is None:
        image_hw = image.shape[:2]
    hw = jnp.asarray(image_hw, jnp.int32)
    box = jnp.asarray(box, jnp.float32)
    xs = _sample_coords(box[0], box[2], ow)
    ys = _sample_coords(box[1], box[3], oh)
    inside = (
        ((ys >= -0.5) & (ys < hw[0] - 0.5))[:, None] & ((xs >= -0.5) & (xs < hw[1] - 0.5))[None, :]
    )
    xs = jnp.clip(xs, 0.0, (hw[1] - 1).astype(jnp.float32))
    ys = jnp.clip(ys, 0.0, (hw[0] - 1).astype(jnp.float32))
    x0 = jnp.floor(xs)
    y0 = jnp.floor(ys)
    fx = xs - x0
    fy = ys - y0
    x0 = x0.astype(jnp.int32)
    y0 = y0.astype(jnp.int32)
    x1 = jnp.minimum(x0 + 1, hw[1] - 1)
    y1 = jnp.minimum(y0 + 1, hw[0] - 1)
    y0, y1, x0, x1 = y0[:, None], y1[:, None], x0[None, :], x1[None, :]
    fx, fy = fx[None, :], fy[:, None]
    if image.ndim == 3:
        fx, fy = fx[..., None], fy[..., None]
    px = lambda yy, xx: image[yy, xx].astype(jnp.float32)  # (oh, ow[, C]) gather
    top = px(y0, x0) * (1 - fx) + px(y0, x1) * fx
    bot = px(y1, x0) * (1 - fx) + px(y1, x1) * fx
    return top * (1 - fy) + bot * fy, inside


def window_to_image(points, box, *, out_hw):
    """Map (N, 2) ``(x, y)`` window-pixel coordinates to image coordinates (float32)."""
    box = jnp.asarray(box, jnp.float32)
    scale = box[2:] / jnp.asarray([out_hw[1], out_hw[0]], jnp.float32)
    return box[:2] - 0.5 + (jnp.asarray(points, jnp.float32) + 0.5) * scale


def image_to_window(points, box, *, out_hw):
    """Map (N, 2) ``(x, y)`` image coordinates to window-pixel coordinates (float32)."""
    box = jnp.asarray(box, jnp.float32)
    scale = box[2:] / jnp.asarray([out_hw[1], out_hw[0]], jnp.float32)
    return (jnp.asarray(points, jnp.float32) - box[:2] + 0.5) / scale - 0.5


def rect_mask(rect, *, shape, offset=0.0):
    """Pixels whose centre lies in a continuous rectangle.

    Args:
      rect: (4,) float ``[x0, y0, x1, y1]`` in the grid's coordinates.
      shape: static ``(h, w)`` of the pixel grid.
      offset: coordinate of the first pixel centre (0.0 when centres sit at integers, as in
        image coordinates; 0.5 when pixel i spans [i, i + 1)).
    Returns:
      (h, w) bool, True where ``x0 <= x < x1`` and ``y0 <= y < y1`` for the pixel centre.
    """
    cx = jnp.arange(shape[1], dtype=jnp.float32) + offset
    cy = jnp.arange(shape[0], dtype=jnp.float32) + offset
    in_x = (cx >= rect[0]) & (cx < rect[2])
    in_y = (cy >= rect[1]) & (cy < rect[3])
    return in_y[:, None] & in_x[None, :]
