"""Statistics of labelled blobs: size filter, intensity-weighted centers (7.3) and mean colors.

Works on one small labelled image (a search window); ``jax.vmap`` it over windows. Blobs are
identified by their root, the smallest flat index among their pixels, which is how
``components.connected_components`` labels them (label = 1 + root), so the same blob found in two
overlapping windows can be recognized by its root's image coordinates.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jvtrack.kernels import components


class Blobs(NamedTuple):
    """The first ``max_blobs`` blobs (in root order) that pass the size filter."""

    center: jax.Array  # (B, 2) float32 (x, y) intensity-weighted center (7.3), window px
    color: jax.Array  # (B, 3) float32 mean value of each channel over the blob's pixels
    area: jax.Array  # (B,) int32 pixel count
    root: jax.Array  # (B,) int32 flat index (row-major) of the blob's root pixel
    touches: jax.Array  # (B,) bool, the blob reaches the image border
    valid: jax.Array  # (B,) bool, a blob is in this slot (weight > 0)


def blob_stats(labels, weights, channels, *, max_blobs, min_area, max_area):
    """Per-blob statistics of a labelled image.

    Args:
      labels: (H, W) int32 from ``components.connected_components`` (0 background).
      weights: (H, W) float32 pixel weights w_j of (7.3) (e.g. the thresholded gray value).
      channels: (H, W, C) float32 values averaged per blob (the color of (7.2)).
      max_blobs: static int B.
      min_area, max_area: () size filter in pixels (inclusive; may be traced).
    Returns:
      Blobs. Center of a blob i: ``sum_j w_j (x_j, y_j) / sum_j w_j`` over its pixels.
    """
    h, w = labels.shape
    n = h * w
    flat = labels.reshape(-1)
    sizes = components.component_sizes(labels)[1:]  # (n,) size of the blob rooted at i
    is_root = flat == jnp.arange(1, n + 1, dtype=jnp.int32)
    keep = is_root & (sizes >= min_area) & (sizes <= max_area)
    # the first B kept roots by B masked minima (cheaper here than jnp.nonzero's prefix sum)
    index = jnp.arange(n, dtype=jnp.int32)
    roots, last = [], jnp.int32(-1)
    for _ in range(max_blobs):
        last = jnp.min(jnp.where(keep & (index > last), index, n))
        roots.append(last)
    root = jnp.stack(roots)
    member = (flat[:, None] == (root + 1)[None, :]).astype(jnp.float32)  # (n, B)
    ys, xs = jnp.divmod(jnp.arange(n, dtype=jnp.int32), w)
    wt = weights.reshape(-1).astype(jnp.float32)
    cols = channels.reshape(n, -1).astype(jnp.float32)
    border = ((ys == 0) | (ys == h - 1) | (xs == 0) | (xs == w - 1)).astype(jnp.float32)
    table = jnp.concatenate(
        [jnp.stack([wt, wt * xs, wt * ys, jnp.ones_like(wt), border], -1), cols], -1
    )
    sums = member.T @ table  # (B, 5 + C)
    total = sums[:, 0]
    safe = jnp.where(total > 0, total, 1.0)
    area = sums[:, 3]
    return Blobs(
        center=sums[:, 1:3] / safe[:, None],
        color=sums[:, 5:] / jnp.maximum(area, 1.0)[:, None],
        area=area.astype(jnp.int32),
        root=root,
        touches=sums[:, 4] > 0,
        valid=(root < n) & (total > 0),
    )


def main_color(mean_rgb):
    """Main color (7.2) of blobs with mean channel values (..., 3) [C_r, C_g, C_b]:
    argmax of S_r = C_r^2 - C_g C_b, S_g = C_g^2 - C_r C_b, S_b = C_b^2 - C_g C_r (the text's
    superscripts 2 belong to the first terms). Returns (...,) int32 0 red, 1 green, 2 blue."""
    r, g, b = mean_rgb[..., 0], mean_rgb[..., 1], mean_rgb[..., 2]
    s = jnp.stack([r * r - g * b, g * g - r * b, b * b - g * r], axis=-1)
    return jnp.argmax(s, axis=-1).astype(jnp.int32)
