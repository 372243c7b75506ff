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


def crop_resize(image, box, *, out_hw, image_hw=None, channels_first=False, interpolation="linear"):
    """Resampling of the window ``box`` of ``image`` into ``out_hw`` pixels.

    Samples outside the real image take the nearest edge pixel (``BORDER_REPLICATE``); the
    returned mask says which output pixels have their centre inside the real image.

    Args:
      image: (H, W, C) or (H, W) uint8 or float; may be zero-padded beyond ``image_hw``.
      box: (4,) float ``[x, y, w, h]`` in 0-based image px.
      out_hw: static ``(oh, ow)``.
      image_hw: (2,) int ``[h, w]`` real image size (default the array's ``H, W``).
      channels_first: static; return (C, oh, ow) planes instead of (oh, ow, C) (cheaper for
        per-channel work that follows, such as :func:`jvtrack.kernels.color.rgb_bin_index`).
      interpolation: static; ``"linear"`` (bilinear, as ``cv2.INTER_LINEAR``) or ``"nearest"``
        (the pixel under each sample centre, as ``cv2.INTER_NEAREST_EXACT``; one read per
        sample instead of four, and only colors that occur in the image).
    Returns:
      ``(crop, inside)``: (oh, ow[, C]) (or (C, oh, ow)) float32 in the image's units, and
      (oh, ow) bool.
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
    if interpolation not in ("linear", "nearest"):
        raise ValueError(f"crop_resize: interpolation must be 'linear' or 'nearest', got {interpolation!r}")
    xs = jnp.clip(xs, 0.0, (hw[1] - 1).astype(jnp.float32))
    ys = jnp.clip(ys, 0.0, (hw[0] - 1).astype(jnp.float32))
    channels = 1 if image.ndim == 2 else image.shape[2]
    flat = image.reshape(-1)
    row_stride = image.shape[1] * channels
    if interpolation == "nearest":
        # floor(c + 0.5): the pixel whose span [i - 0.5, i + 0.5) holds the sample centre
        near = (jnp.floor(ys + 0.5).astype(jnp.int32)[:, None] * row_stride
                + jnp.floor(xs + 0.5).astype(jnp.int32)[None, :] * channels)
        planes = [flat[near + c].astype(jnp.float32) for c in range(channels)]
    else:
        planes = _bilinear_planes(flat, xs, ys, hw, row_stride, channels)
    if image.ndim == 2:
        return planes[0], inside
    return jnp.stack(planes, axis=0 if channels_first else -1), inside


def _bilinear_planes(flat, xs, ys, hw, row_stride, channels):
    """Bilinear samples at clipped coordinates xs (ow,), ys (oh,): list of (oh, ow) float32."""
    x0 = jnp.floor(xs)
    y0 = jnp.floor(ys)
    fx = (xs - x0)[None, :]
    fy = (ys - y0)[:, None]
    x0 = x0.astype(jnp.int32)
    y0 = y0.astype(jnp.int32)
    x1 = jnp.minimum(x0 + 1, hw[1] - 1)
    y1 = jnp.minimum(y0 + 1, hw[0] - 1)
    # one scalar gather per channel and corner from the flat image: each channel comes out as a
    # contiguous plane (a gather of (oh, ow, C) rows is slower on XLA:CPU, and so is everything
    # that reads its stride-C channels)
    corners = [(yy[:, None] * row_stride + xx[None, :] * channels) for yy in (y0, y1) for xx in (x0, x1)]

    def plane(c):
        p00, p01, p10, p11 = (flat[k + c].astype(jnp.float32) for k in corners)
        return (p00 * (1 - fx) + p01 * fx) * (1 - fy) + (p10 * (1 - fx) + p11 * fx) * fy

    return [plane(c) for c in range(channels)]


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
