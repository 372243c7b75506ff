"""Connected-component labelling of binary masks in fixed-shape JAX.

Algorithm: every foreground pixel starts with its own flat index as label; each round takes the
minimum label over the pixel's neighbourhood (foreground only) and then jumps pointers
(``label <- label[label]``, twice), until nothing changes (``lax.while_loop``). On convergence each
component carries the smallest flat index among its pixels, so labels are stable and independent
of scan order. The partition equals ``cv2.connectedComponents``'s (its numbering differs).
"""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax import lax


def _neighbour_min(lab, sentinel, connectivity):
    if connectivity == 8:
        return lax.reduce_window(lab, sentinel, lax.min, (3, 3), (1, 1), ((1, 1), (1, 1)))
    p = jnp.pad(lab, 1, constant_values=sentinel)
    return jnp.minimum(
        jnp.minimum(p[1:-1, 1:-1], jnp.minimum(p[:-2, 1:-1], p[2:, 1:-1])),
        jnp.minimum(p[1:-1, :-2], p[1:-1, 2:]),
    )


def connected_components(mask, *, connectivity=8):
    """Label the connected foreground regions of a mask.

    Args:
      mask: (H, W) bool.
      connectivity: static 8 (default, as OpenCV's) or 4.
    Returns:
      (H, W) int32 labels: 0 on background; on a component, 1 + the smallest row-major flat
      index ``y * W + x`` among its pixels.
    """
    mask = jnp.asarray(mask, jnp.bool_)
    if mask.ndim != 2:
        raise ValueError(f"connected_components expects a (H, W) mask, got shape {mask.shape}")
    if connectivity not in (4, 8):
        raise ValueError(f"connectivity must be 4 or 8, got {connectivity}")
    h, w = mask.shape
    n = h * w
    sentinel = np.int32(n)  # a concrete init value for reduce_window
    flat_ids = jnp.arange(n, dtype=jnp.int32).reshape(h, w)
    lab0 = jnp.where(mask, flat_ids, sentinel)

    def jump(lab):
        ext = jnp.append(lab.reshape(-1), sentinel)  # ext[n] = sentinel for background
        return ext[lab]

    def body(carry):
        lab, _ = carry
        new = jnp.where(mask, _neighbour_min(lab, sentinel, connectivity), sentinel)
        new = jump(jump(new))
        return new, jnp.any(new != lab)

    lab, _ = lax.while_loop(lambda c: c[1], body, (lab0, jnp.bool_(True)))
    return jnp.where(mask, lab + 1, 0)


def component_sizes(labels):
    """Pixel count of each label id.

    Args:
      labels: (H, W) int32 from :func:`connected_components`.
    Returns:
      (H * W + 1,) int32 ``sizes[k]`` = number of pixels labelled k (``sizes[0]`` background).
    """
    labels = jnp.asarray(labels, jnp.int32)
    n = labels.size
    return jnp.zeros((n + 1,), jnp.int32).at[labels.reshape(-1)].add(1)
