"""Axis-aligned crops resampled to a fixed size, and the maps between window and image pixels.

Convention (OpenCV's): pixel centres sit at integer coordinates, so a box ``[x, y, w, h]``
covers the continuous region ``[x - 0.5, x + w - 0.5] x [y - 0.5, y + h - 0.5]``, and the box
``[0, 0, W, H]`` is the whole image. Output pixel ``j`` of a window ``ow`` pixels wide has its
centre at image ``x - 0.5 + (j + 0.5) * w / ow`` (as ``cv2.resize`` with ``INTER_LINEAR``).
"""
from __future__ import annotations

import jax.numpy as jnp

from jvtrack.kernels.materialize import materialize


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
    if interpolation not in ("linear", "nearest"):
        raise ValueError(f"crop_resize: interpolation must be 'linear' or 'nearest', got {interpolation!r}")
    channels = 1 if image.ndim == 2 else image.shape[2]
    strides = (image.shape[1] * channels, channels)
    # the per-row and per-column vectors (inside flags, flat pixel offsets) are computed once per
    # window: otherwise XLA fuses their arithmetic into the (oh, ow) gathers and masks and redoes
    # it per output pixel (measured: 5x the cost of the whole crop at 120 x 120)
    spans = materialize(lambda b, s: _sampling(b, s, (oh, ow), strides, interpolation), box, hw)
    inside = spans[0][0][:, None] & spans[1][0][None, :]
    flat = image.reshape(-1)
    if interpolation == "nearest":
        (_, rows), (_, cols) = spans
        planes = [flat[rows[:, None] + cols[None, :] + c].astype(jnp.float32) for c in range(channels)]
    else:
        (_, r0, r1), (_, c0, c1) = spans
        # the weights stay outside the loop, so the crop is differentiable in ``box``
        fy, fx = (c - jnp.floor(c) for c in _clipped(_sample_centres(box, (oh, ow)), hw))
        fx, fy = fx[None, :], fy[:, None]
        corners = [rr[:, None] + cc[None, :] for rr in (r0, r1) for cc in (c0, c1)]

        def plane(c):
            p00, p01, p10, p11 = (flat[k + c].astype(jnp.float32) for k in corners)
            return (p00 * (1 - fx) + p01 * fx) * (1 - fy) + (p10 * (1 - fx) + p11 * fx) * fy

        planes = [plane(c) for c in range(channels)]
    if image.ndim == 2:
        return planes[0], inside
    return jnp.stack(planes, axis=0 if channels_first else -1), inside


def _sample_centres(box, out_hw):
    """Sample centres ``(ys (oh,), xs (ow,))`` of the window ``box`` in image px."""
    return _sample_coords(box[1], box[3], out_hw[0]), _sample_coords(box[0], box[2], out_hw[1])


def _clipped(centres, hw):
    """``(ys, xs)`` clipped into the real image ``hw``."""
    return tuple(jnp.clip(c, 0.0, (hw[k] - 1).astype(jnp.float32)) for k, c in enumerate(centres))


def _sampling(box, hw, out_hw, strides, interpolation):
    """Per axis (rows, then columns): the inside flags of the sample centres and the flat offsets
    of the pixels they read: the nearest one, or the bilinear pair (clamped to the image)."""
    raw = _sample_centres(box, out_hw)
    out = []
    for axis, (r, c, stride) in enumerate(zip(raw, _clipped(raw, hw), strides)):
        inside = (r >= -0.5) & (r < hw[axis] - 0.5)
        if interpolation == "nearest":
            out.append((inside, jnp.floor(c + 0.5).astype(jnp.int32) * stride))
        else:
            i = jnp.floor(c).astype(jnp.int32)
            out.append((inside, i * stride, jnp.minimum(i + 1, hw[axis] - 1) * stride))
    return tuple(out)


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
    def spans(rect):
        cx = jnp.arange(shape[1], dtype=jnp.float32) + offset
        cy = jnp.arange(shape[0], dtype=jnp.float32) + offset
        return (cy >= rect[1]) & (cy < rect[3]), (cx >= rect[0]) & (cx < rect[2])

    # computed once: the arithmetic that made ``rect`` would otherwise be redone per pixel
    in_y, in_x = materialize(spans, jnp.asarray(rect, jnp.float32))
    return in_y[:, None] & in_x[None, :]
