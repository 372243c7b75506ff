"""Axis-aligned crops resampled to a fixed size (a search window).

Boxes and the window's pixel grid follow :mod:`jvtrack.kernels.boxes`: output pixel ``j`` of a
window ``ow`` pixels wide has its center at image ``x - 0.5 + (j + 0.5) * w / ow`` (as
``cv2.resize`` with ``INTER_LINEAR``), and ``[0, 0, W, H]`` is the whole image.
"""
from __future__ import annotations

import jax.numpy as jnp

from jvtrack.kernels import boxes
from jvtrack.kernels.materialize import materialize


def crop_resize(image, box, *, out_hw, image_hw=None, channels_first=False, interpolation="linear"):
    """Resampling of the window ``box`` of ``image`` into ``out_hw`` pixels.

    Samples outside the real image take the nearest edge pixel (``BORDER_REPLICATE``); the
    returned mask says which output pixels have their center inside the real image.

    Args:
      image: (H, W, C) or (H, W) uint8 or float; may be zero-padded beyond ``image_hw``.
      box: (4,) float ``[x, y, w, h]`` in 0-based image px.
      out_hw: static ``(oh, ow)``.
      image_hw: (2,) int ``[h, w]`` real image size (default the array's ``H, W``).
      channels_first: static; return (C, oh, ow) planes instead of (oh, ow, C) (cheaper for
        per-channel work that follows, such as :func:`jvtrack.kernels.color_space.rgb_bin_index`).
      interpolation: static; ``"linear"`` (bilinear, as ``cv2.INTER_LINEAR``) or ``"nearest"``
        (the pixel under each sample center, as ``cv2.INTER_NEAREST_EXACT``; one read per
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
        raise ValueError("crop_resize: interpolation must be 'linear' or 'nearest', "
                         f"got {interpolation!r}")
    channels = 1 if image.ndim == 2 else image.shape[2]
    strides = (image.shape[1] * channels, channels)
    # the per-row and per-column vectors (inside flags, flat pixel offsets) are computed once per
    # window: otherwise XLA fuses their arithmetic into the (oh, ow) gathers and masks and redoes
    # it per output pixel (kernels.materialize)
    spans = materialize(lambda b, s: _sampling(b, s, (oh, ow), strides, interpolation), box, hw)
    inside = spans[0][0][:, None] & spans[1][0][None, :]
    flat = image.reshape(-1)
    if interpolation == "nearest":
        (_, rows), (_, cols) = spans
        planes = [flat[rows[:, None] + cols[None, :] + c].astype(jnp.float32)
                  for c in range(channels)]
    else:
        (_, r0, r1), (_, c0, c1) = spans
        # the weights stay outside the loop, so the crop is differentiable in ``box``
        centers = _clipped(boxes.sample_centers(box, out_hw=(oh, ow)), hw)
        fy, fx = (c - jnp.floor(c) for c in centers)
        fx, fy = fx[None, :], fy[:, None]
        corners = [rr[:, None] + cc[None, :] for rr in (r0, r1) for cc in (c0, c1)]

        def plane(c):
            p00, p01, p10, p11 = (flat[k + c].astype(jnp.float32) for k in corners)
            return (p00 * (1 - fx) + p01 * fx) * (1 - fy) + (p10 * (1 - fx) + p11 * fx) * fy

        planes = [plane(c) for c in range(channels)]
    if image.ndim == 2:
        return planes[0], inside
    return jnp.stack(planes, axis=0 if channels_first else -1), inside


def _clipped(centers, hw):
    """``(ys, xs)`` clipped into the real image ``hw``."""
    return tuple(jnp.clip(c, 0.0, (hw[k] - 1).astype(jnp.float32)) for k, c in enumerate(centers))


def _sampling(box, hw, out_hw, strides, interpolation):
    """Per axis (rows, then columns): the inside flags of the sample centers and the flat offsets
    of the pixels they read: the nearest one, or the bilinear pair (clamped to the image)."""
    raw = boxes.sample_centers(box, out_hw=out_hw)
    out = []
    for axis, (r, c, stride) in enumerate(zip(raw, _clipped(raw, hw), strides)):
        inside = (r >= -0.5) & (r < hw[axis] - 0.5)
        if interpolation == "nearest":
            out.append((inside, jnp.floor(c + 0.5).astype(jnp.int32) * stride))
        else:
            i = jnp.floor(c).astype(jnp.int32)
            out.append((inside, i * stride, jnp.minimum(i + 1, hw[axis] - 1) * stride))
    return tuple(out)
