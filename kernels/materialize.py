"""Compute a value once into a buffer, out of the reach of XLA's fusion.

XLA fuses cheap elementwise producers into each of their consumers. When a value such as a
per-pixel bin index (a few dozen elementwise operations) is read by several gathers and scatters,
XLA:CPU recomputes it inside every one of them, and inside a gather in scalar code; and a small
vector broadcast into an image-sized consumer (a crop's sample coordinates, a rectangle's row
and column spans) has its whole arithmetic redone per pixel. The color tracker's step has both:
its window's HSV bin index, read by the back-projection gather and the histogram scatters, and
the coordinates of its window crop. ``lax.optimization_barrier`` does not help there: XLA:CPU
drops it before fusion.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp


def materialize(fn, *args):
    """``fn(*args)``, computed once into a buffer that consumers read instead of recomputing it.

    ``fn`` runs as the body of a one-trip ``lax.while_loop`` whose trip count XLA cannot see at
    compile time, so its result is a loop output, which no consumer can fuse into. Works under
    ``jit`` and ``vmap``; reverse-mode gradients do not flow through it (``while_loop``), so keep
    it to integer or constant results (offsets, masks, bin indices).

    Args:
      fn: function of ``args`` returning a pytree of arrays.
      args: arrays (the first element of their first leaf sets the trip count: 1, or 2 when
        it is NaN; running ``fn`` twice gives the same result).
    Returns:
      ``fn(*args)``.
    """
    leaves = jax.tree.leaves(args)
    if not leaves:
        raise ValueError("materialize needs at least one array argument")
    # 1 + isnan(x): XLA cannot fold it to a constant (a loop of a known single trip is inlined)
    first = jnp.ravel(jnp.asarray(leaves[0]))[0].astype(jnp.float32)
    trips = 1 + (first != first).astype(jnp.int32)
    shape = jax.eval_shape(fn, *args)
    init = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shape)

    def body(carry):
        count, _ = carry
        return count + 1, fn(*args)

    return jax.lax.while_loop(lambda carry: carry[0] < trips, body, (jnp.int32(0), init))[1]
