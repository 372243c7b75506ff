"""Integral images (summed-area tables) and rectangle sums from them."""
from __future__ import annotations

import jax.numpy as jnp
from jax import lax


def integral_image(x):
    """Summed-area table of a 2-D array, as ``cv2.integral``.

    Args:
      x: (H, W) numeric.
    Returns:
      (H + 1, W + 1) float32 ``ii`` with ``ii[y, x] = sum(x[:y, :x])`` (zero first row/column).
    """
    x = jnp.asarray(x, jnp.float32)
    if x.ndim != 2:
        raise ValueError(f"integral_image expects a (H, W) array, got shape {x.shape}")
    # associative scans: log-depth on XLA:CPU, where cumsum lowers to an O(n^2) reduce_window
    ii = lax.associative_scan(jnp.add, lax.associative_scan(jnp.add, x, axis=0), axis=1)
    return jnp.pad(ii, ((1, 0), (1, 0)))


def box_sums(ii, x0, y0, x1, y1):
    """Sums of the source array over pixel rectangles ``[y0, y1) x [x0, x1)``.

    Args:
      ii: (H + 1, W + 1) float32 from :func:`integral_image`.
      x0, y0, x1, y1: int arrays (broadcastable to each other) of rectangle corners in pixels;
        clipped into the image, so rectangles partly outside sum their inside part (and empty
        or inverted rectangles sum to 0).
    Returns:
      the broadcast shape, float32.
    """
    h, w = ii.shape[0] - 1, ii.shape[1] - 1
    x0 = jnp.clip(jnp.asarray(x0, jnp.int32), 0, w)
    x1 = jnp.clip(jnp.asarray(x1, jnp.int32), 0, w)
    y0 = jnp.clip(jnp.asarray(y0, jnp.int32), 0, h)
    y1 = jnp.clip(jnp.asarray(y1, jnp.int32), 0, h)
    x1 = jnp.maximum(x1, x0)
    y1 = jnp.maximum(y1, y0)
    return ii[y1, x1] - ii[y0, x1] - ii[y1, x0] + ii[y0, x0]
