"""Non-uniform cells of the descriptor space (5.1, 5.2; section 5.2.1), with fixed shapes.

The dissertation builds the cells by recursion: start from a ``base^3`` grid of the (3-D)
descriptor space; compute each cell's uniqueness

    d(C) = (n_target - n_background) / (n_target + n_background)                      (5.1)

and split a cell into ``2^3`` sub-cells while it is not unique (``d(C) <= theta_u``) and holds
more than ``N_t`` descriptors (``n_target + n_background > min_count``), down to ``depth``
splits. That recursion does not jit as written. Here the descriptors are counted once on the
finest grid (``G = base * 2**depth`` levels per axis), the counts are pooled level by level
(a level-``l`` cell is a ``(2**(depth - l))^3`` block of fine bins), and the recursion becomes a
top-down pass that, for every fine bin, picks the first level whose cell does not split. The
result is a lookup table fine bin -> cell.

Cells are numbered by *slots*: level ``l`` holds ``(base * 2**l)^3`` slots, starting after the
slots of the coarser levels; within a level a slot is the flat index ``(i0 * g + i1) * g + i2``
of the cell on that level's ``g^3`` grid. Only the cells of the partition (``leaf``) are used by
the tracker; the other slots hold the pooled counts of their blocks.

Empty cells (no descriptors; ``d`` is 0 / 0) inherit the uniqueness of their parent cell (a
reading the text leaves open: a split makes a cell's empty parts neither more nor less unique
than the cell they came from). An empty cell on level 0 has uniqueness 0.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np


class CellTable(NamedTuple):
    """The partition of the descriptor space into cells, and their uniqueness.

    ``S = sum_l (base * 2**l)^3`` slots over levels ``0..depth``; ``F = G^3`` fine bins.
    """

    cell_of_bin: jnp.ndarray  # (F,) int32 slot of the cell that holds each fine bin
    uniqueness: jnp.ndarray  # (S,) float32 d(C) in [-1, 1] of every slot (empty: parent's)
    target: jnp.ndarray  # (S,) float32 target descriptors in every slot
    background: jnp.ndarray  # (S,) float32 background descriptors in every slot
    leaf: jnp.ndarray  # (S,) bool slot is a cell of the partition


def fine_levels(*, base: int, depth: int) -> int:
    """Levels per axis of the finest grid: ``base * 2**depth``."""
    if base < 1 or depth < 0:
        raise ValueError(f"cells: need base >= 1 and depth >= 0, got base={base}, depth={depth}")
    return base * 2**depth


def level_offsets(*, base: int, depth: int) -> tuple[int, ...]:
    """First slot of each level ``0..depth`` and, last, the total number of slots ``S``."""
    out, total = [], 0
    for level in range(depth + 1):
        out.append(total)
        total += (base * 2**level) ** 3
    return tuple(out) + (total,)


def fine_to_level(*, base: int, depth: int, level: int) -> np.ndarray:
    """(F,) int32 flat index on level ``level`` of the cell holding each fine bin (a constant)."""
    g_fine = base * 2**depth
    g = base * 2**level
    r = 2 ** (depth - level)
    i = np.arange(g_fine) // r
    idx = (i[:, None, None] * g + i[None, :, None]) * g + i[None, None, :]
    return idx.reshape(-1).astype(np.int32)


def pool_levels(fine_counts, *, base: int, depth: int):
    """Counts of every level's cells from counts on the finest grid.

    Args:
      fine_counts: (F,) float, ``F = (base * 2**depth)^3``, counts per fine bin.
    Returns:
      (S,) float32 counts per slot (levels ``0..depth`` concatenated, see the module docstring).
    """
    g_fine = fine_levels(base=base, depth=depth)
    x = jnp.asarray(fine_counts, jnp.float32)
    if x.shape != (g_fine**3,):
        raise ValueError(f"pool_levels: fine_counts must be ({g_fine**3},), got {x.shape}")
    out = []
    for level in range(depth + 1):
        g, r = base * 2**level, 2 ** (depth - level)
        out.append(x.reshape(g, r, g, r, g, r).sum(axis=(1, 3, 5)).reshape(-1))
    return jnp.concatenate(out)


def uniqueness(target, background):
    """d(C) of eq. 5.1 from target and background counts; 0 where both are 0.

    Args:
      target, background: (...) float counts (same shape).
    Returns:
      (...) float32 in [-1, 1].
    """
    t = jnp.asarray(target, jnp.float32)
    b = jnp.asarray(background, jnp.float32)
    n = t + b
    return jnp.where(n > 0, (t - b) / jnp.where(n > 0, n, 1.0), 0.0)


def _upsample(x, g):
    """(g^3,) level array -> ((2g)^3,) array of the next level (each cell to its 8 children)."""
    x = x.reshape(g, 1, g, 1, g, 1)
    return jnp.broadcast_to(x, (g, 2, g, 2, g, 2)).reshape(-1)


def build_cells(
    fine_target, fine_background, *, base: int, depth: int, theta_u, min_count
) -> CellTable:
    """Split the descriptor space into non-uniform cells (the recursion of 5.2, fixed shapes).

    A cell on a level below ``depth`` splits when ``d(C) <= theta_u`` and its descriptor count
    ``n_target + n_background > min_count``; every fine bin belongs to the first cell on its path
    from level 0 down that does not split.

    Args:
      fine_target: (F,) float target descriptor counts per fine bin, ``F = (base * 2**depth)^3``.
      fine_background: (F,) float background descriptor counts per fine bin.
      base: static levels per axis of the first grid (16 in 5.3.1).
      depth: static maximum number of splits.
      theta_u: () float uniqueness threshold (0.05 in 5.3.1); may be traced.
      min_count: () float ``N_t``; may be traced.
    Returns:
      :class:`CellTable`.
    """
    offsets = level_offsets(base=base, depth=depth)
    t = pool_levels(fine_target, base=base, depth=depth)
    b = pool_levels(fine_background, base=base, depth=depth)
    d_raw = uniqueness(t, b)
    n = t + b
    # Uniqueness with empty cells inheriting their parent's, level by level.
    d_levels = []
    for level in range(depth + 1):
        lo, hi = offsets[level], offsets[level + 1]
        own = d_raw[lo:hi]
        if level == 0:
            d_levels.append(own)
        else:
            parent = _upsample(d_levels[-1], base * 2 ** (level - 1))
            d_levels.append(jnp.where(n[lo:hi] > 0, own, parent))
    d = jnp.concatenate(d_levels)
    splits = (d <= theta_u) & (n > min_count)
    # Top-down pass: the first non-splitting cell on each fine bin's path is its cell.
    f = fine_levels(base=base, depth=depth) ** 3
    cell = jnp.zeros((f,), jnp.int32)
    assigned = jnp.zeros((f,), bool)
    leaf_parts = []
    reaches = None  # (level cells,) bool: every ancestor of the cell split
    for level in range(depth + 1):
        lo, hi = offsets[level], offsets[level + 1]
        idx = jnp.asarray(fine_to_level(base=base, depth=depth, level=level))
        stops = ~splits[lo:hi] if level < depth else jnp.ones((hi - lo,), bool)
        reaches = (
            jnp.ones((hi - lo,), bool)
            if level == 0
            else _upsample(reaches & splits[offsets[level - 1] : lo], base * 2 ** (level - 1))
        )
        leaf_parts.append(reaches & stops)
        take = ~assigned & stops[idx]
        cell = jnp.where(take, lo + idx, cell)
        assigned = assigned | stops[idx]
    return CellTable(
        cell_of_bin=cell, uniqueness=d, target=t, background=b, leaf=jnp.concatenate(leaf_parts)
    )


def bin_uniqueness(table: CellTable):
    """(F,) float32 uniqueness of the cell holding each fine bin (the lookup table of 5.2)."""
    return table.uniqueness[table.cell_of_bin]


__all__ = [
    "CellTable",
    "bin_uniqueness",
    "build_cells",
    "fine_levels",
    "fine_to_level",
    "level_offsets",
    "pool_levels",
    "uniqueness",
]
