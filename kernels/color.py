"""Color spaces: RGB -> HSV and the quantization of HSV into histogram bins."""
from __future__ import annotations

import jax.numpy as jnp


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
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    # The hue formula is picked by argmax, not by exact tests such as max(r, g, b) == r: compiled
    # under vmap, XLA may round the two sides of such a test differently and take the wrong
    # formula (hue off by up to 5/6). Ties go to r, then g, then b, as cv2.
    first = jnp.argmax(rgb, axis=-1)
    v = jnp.max(rgb, axis=-1)
    chroma = v - jnp.min(rgb, axis=-1)
    s = jnp.where(v > 0, chroma / jnp.where(v > 0, v, 1.0), 0.0)
    safe = jnp.where(chroma > 0, chroma, 1.0)
    h = jnp.where(
        first == 0, (g - b) / safe, jnp.where(first == 1, 2.0 + (b - r) / safe, 4.0 + (r - g) / safe)
    )
    h = jnp.where(chroma > 0, h / 6.0, 0.0)
    h = jnp.where(h < 0, h + 1.0, h)
    h = jnp.where(h >= 1.0, h - 1.0, h)
    return jnp.stack([h, s, v], axis=-1)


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
    n = jnp.asarray(bins, jnp.float32)
    q = jnp.clip(jnp.floor(jnp.asarray(hsv, jnp.float32) * n), 0, n - 1).astype(jnp.int32)
    return (q[..., 0] * bins[1] + q[..., 1]) * bins[2] + q[..., 2]
