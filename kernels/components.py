"""Connected-component labelling of binary masks in fixed-shape JAX.

Algorithm: every foreground pixel starts with its own flat index as label. Each round takes the
minimum label over the pixel's neighbourhood (foreground only; 3-tap minima of shifted slices,
which XLA fuses) and jumps pointers once (``label <- label[label]``); rounds repeat until nothing
changes (``lax.while_loop``). The number of rounds grows with the components' geodesic length
(blobs need a few, long thin corridors many), so label small grids (the color tracker labels a
30 x 30 block grid). On convergence each component carries the smallest flat index among its
pixels, so labels are stable and independent of scan order. The partition equals
``cv2.connectedComponents``'s (its numbering differs).
"""

from __future__ import annotations

import functools

import jax.numpy as jnp
from jax import lax


def _neighbour_min(lab, sentinel, connectivity):
    """The minimum of ``lab`` (H, W) over each pixel's 3 x 3 neighbourhood (8-connectivity: a
    3-tap minimum along rows, then along columns) or its cross (4: the smaller of the two 3-tap
    minima), with ``sentinel`` beyond the edges."""

    def taps(x, axis):
        n = x.shape[axis]
        p = jnp.pad(
            x, [(1, 1) if a == axis else (0, 0) for a in range(2)], constant_values=sentinel
        )
        return functools.reduce(
            jnp.minimum, [lax.slice_in_dim(p, k, k + n, axis=axis) for k in range(3)]
        )

    if connectivity == 8:
        return taps(taps(lab, 1), 0)
    return jnp.minimum(taps(lab, 0), taps(lab, 1))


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
    sentinel = n
    lab0 = jnp.where(mask, jnp.arange(n, dtype=jnp.int32).reshape(h, w), sentinel)

    def jump(lab):
        ext = jnp.append(lab.reshape(-1), sentinel)  # ext[n] = sentinel for background
        return ext[lab]

    # one round per loop trip: in the color tracker (30 x 30 grids) less time per frame than two
    # rounds with two jumps each, and fewer ops per trip than the 9-tap minimum
    def body(carry):  # the mask rides in the carry: no captured constants, so eager calls
        lab, fg, _ = carry  # of the same shape reuse one compiled loop
        new = jump(jnp.where(fg, _neighbour_min(lab, sentinel, connectivity), sentinel))
        return new, fg, jnp.any(new != lab)

    lab, _, _ = lax.while_loop(lambda c: c[2], body, (lab0, mask, jnp.bool_(True)))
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
