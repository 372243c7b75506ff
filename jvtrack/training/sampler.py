"""Training windows as section 6.6 draws them (GOTURN-like).

The search window of a sample is where a tracker would look if its previous box were off: the
box's center moves by ``t * (w, h)`` and its size by the factors ``1 + s`` (per axis), with
``t`` and ``s`` Laplace-distributed about 0 (6.6): ``b_t = 1/15`` for the shift and
``b_s = 1/5`` for the scale, as the dissertation gives them (GOTURN uses them the other way
round). The scale change is kept within +-0.4, and the shift within +-0.6 box sides, so that
the target's center stays inside the window (twice the moved box, whose half side is at least
0.6 box sides) whatever the scale: both by sampling the truncated Laplace distribution exactly
(inverse CDF), not by clipping. Samples come in two kinds: pairs of frames of one sequence
(target window in one frame, search window in a later one) and single frames (the paper's
static ImageNet images: target and search window in the same frame).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.kernels import boxes

B_SHIFT = 1.0 / 15.0  # b_t of (6.6), in box sides
B_SCALE = 1.0 / 5.0  # b_s of (6.6)
MAX_SCALE_CHANGE = 0.4  # |s| < 0.4 (6.6)
MAX_SHIFT = 1.0 - MAX_SCALE_CHANGE  # |t| < 0.6 keeps the center in any window


def truncated_laplace(key, shape, *, b, limit):
    """Laplace(0, b) samples conditioned on ``|x| < limit``: float32 array of ``shape``.

    Inverse CDF of the magnitude, ``|x| = -b log(1 - u (1 - exp(-limit / b)))``, with a random
    sign."""
    k_mag, k_sign = jax.random.split(key)
    u = jax.random.uniform(k_mag, shape)
    mag = -b * jnp.log1p(-u * (1.0 - jnp.exp(-limit / b)))
    sign = jnp.where(jax.random.bernoulli(k_sign, 0.5, shape), 1.0, -1.0)
    return (sign * mag).astype(jnp.float32)


class Motion(NamedTuple):
    """One sample's perturbation of the previous box."""

    shift: jax.Array  # (2,) float32 center shift in box sides (x, y)
    scale: jax.Array  # (2,) float32 size factors (x, y), 1 +- < 0.4


def sample_motion(key, *, b_shift=B_SHIFT, b_scale=B_SCALE,
                  max_scale_change=MAX_SCALE_CHANGE) -> Motion:
    """A :class:`Motion` drawn as 6.6 says (see the module docstring)."""
    k_t, k_s = jax.random.split(key)
    shift = truncated_laplace(k_t, (2,), b=b_shift, limit=1.0 - max_scale_change)
    scale = 1.0 + truncated_laplace(k_s, (2,), b=b_scale, limit=max_scale_change)
    return Motion(shift, scale)


def moved_box(box, motion: Motion):
    """The previous box a tracker would hold: ``box`` (4,) with its center shifted by
    ``motion.shift`` box sides and its size scaled by ``motion.scale``."""
    box = jnp.asarray(box, jnp.float32)
    c = boxes.center(box) + motion.shift * box[2:]
    return boxes.from_center(c, box[2:] * motion.scale)


def frame_pairs(rng: np.random.Generator, length: int, *, per_frame: int, max_gap: int,
                static_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (target frame, search frame) of one sequence of ``length`` frames.

    Every frame is the target of ``per_frame`` samples; a ``static_fraction`` of them search the
    same frame, the others a frame 1..max_gap later (or earlier at the end of the sequence).
    Returns ``(targets (N,), searches (N,))`` int64, N = length * per_frame.
    """
    targets = np.repeat(np.arange(length), per_frame)
    gaps = rng.integers(1, max_gap + 1, targets.size)
    later = targets + gaps
    searches = np.where(later < length, later, np.maximum(targets - gaps, 0))
    static = rng.random(targets.size) < static_fraction
    return targets, np.where(static | (length == 1), targets, searches)
