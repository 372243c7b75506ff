"""Color spaces: RGB -> HSV and the quantization of HSV into histogram bins."""

from __future__ import annotations

import jax.numpy as jnp


def _hsv_planes(r, g, b):
    """float32 planes r, g, b in [0, 1] -> planes h, s, v (see :func:`rgb_to_hsv`)."""
    # The hue formula is picked by comparisons, not by exact tests such as max(r, g, b) == r:
    # compiled under vmap, XLA may round the two sides of such a test differently and take the
    # wrong formula (hue off by up to 5/6). Ties go to r, then g, then b, as cv2.
    v = jnp.maximum(jnp.maximum(r, g), b)
    chroma = v - jnp.minimum(jnp.minimum(r, g), b)
    s = jnp.where(v > 0, chroma / jnp.where(v > 0, v, 1.0), 0.0)
    safe = jnp.where(chroma > 0, chroma, 1.0)
    first_r = (r >= g) & (r >= b)
    first_g = ~first_r & (g >= b)
    h = jnp.where(
        first_r, (g - b) / safe, jnp.where(first_g, 2.0 + (b - r) / safe, 4.0 + (r - g) / safe)
    )
    h = jnp.where(chroma > 0, h / 6.0, 0.0)
    h = jnp.where(h < 0, h + 1.0, h)
    h = jnp.where(h >= 1.0, h - 1.0, h)
    return h, s, v


def rgb_to_hsv(rgb):
    """Convert RGB to HSV, as ``cv2.cvtColor(rgb / 255, cv2.COLOR_RGB2HSV)`` with H / 360.

    Args:
      rgb: (..., 3) uint8 or float RGB in [0, 255].
    Returns:
      (..., 3) float32 ``[h, s, v]``: h in [0, 1) as a fraction of a full turn (0 red, 1/3 green,
      2/3 blue), s = (max - min) / max (0 where max = 0), v = max / 255, both in [0, 1]. Gray
      pixels (max = min) get h = 0.
    """
    rgb = jnp.asarray(rgb, jnp.float32) / 255.0
    return jnp.stack(_hsv_planes(rgb[..., 0], rgb[..., 1], rgb[..., 2]), axis=-1)


def flat_bin_index(a, b, c, bins):
    """Flat histogram bin of three planes in [0, 1], each quantized uniformly into ``bins[k]``
    levels (1 falls into the last level; values outside [0, 1] are clipped).

    Args:
      a, b, c: (...) float planes (the same shape); bins: (3,) static ints.
    Returns:
      (...) int32 ``(ia * bins[1] + ib) * bins[2] + ic`` in [0, prod(bins)).
    """
    def level(x, n):
        return jnp.clip(jnp.floor(x * jnp.float32(n)), 0, n - 1).astype(jnp.int32)

    return (level(a, bins[0]) * bins[1] + level(b, bins[1])) * bins[2] + level(c, bins[2])


def hsv_bin_index(hsv, *, bins=(12, 12, 5)):
    """Flat histogram bin of each HSV color.

    Each channel in [0, 1] is quantized uniformly into ``bins[c]`` levels (value 1 falls into the
    last level; values outside [0, 1] are clipped).

    Args:
      hsv: (..., 3) float HSV as returned by :func:`rgb_to_hsv`.
      bins: (3,) static ints, levels of H, S, V.
    Returns:
      (...) int32 flat index ``(ih * bins[1] + is) * bins[2] + iv`` in [0, prod(bins)).
    """
    hsv = jnp.asarray(hsv, jnp.float32)
    return flat_bin_index(hsv[..., 0], hsv[..., 1], hsv[..., 2], bins)


def rgb_bin_index(rgb, *, bins=(12, 12, 5), channel_axis=-1):
    """``hsv_bin_index(rgb_to_hsv(rgb), bins=bins)`` without building the HSV array.

    On XLA:CPU a channel-first (planar) input is the faster one: every plane is a contiguous
    vector, where a trailing axis of 3 is read with stride 3.

    Args:
      rgb: uint8 or float RGB in [0, 255], channels on ``channel_axis`` (static): (..., 3) or
        (3, ...).
      bins: (3,) static ints, levels of H, S, V.
    Returns:
      the other axes' shape, int32 flat bin index in [0, prod(bins)).
    """
    rgb = jnp.moveaxis(jnp.asarray(rgb, jnp.float32) / 255.0, channel_axis, 0)
    if rgb.shape[0] != 3:
        raise ValueError(
            f"rgb_bin_index: axis {channel_axis} must hold 3 channels, got {rgb.shape}"
        )
    return flat_bin_index(*_hsv_planes(rgb[0], rgb[1], rgb[2]), bins)
