"""The unique target representation (section 5.2.1) and its update (5.2.4): eqs. 5.1, 5.2, 5.7,
5.10, 5.11 and the track-ability check.

The readings chosen where the text is open:

- Descriptors: the HSV of each window pixel on a fine ``(base * 2**depth)^3`` grid, or, when
  the first frame's colors cannot be tracked and intensity and gradients do better
  (:func:`jvtrack.trackers.trackability.prefers_gradients`: 5.3's "one needs to use more
  complicated descriptors"; chapter 5's cells take any descriptor), its intensity, gradient
  orientation and magnitude on the same grid (:mod:`jvtrack.kernels.intensity_gradient`). The
  choice is made once, at the first frame, and kept (decision record: "Vote tracker:
  intensity and gradient descriptors where colors cannot be tracked"). The model
  keeps target and background descriptor counts per fine bin; the non-uniform cells (5.1, 5.2)
  are rebuilt from them every frame (:func:`partition`, :mod:`jvtrack.trackers.vote.cells`).
  Target = inside the box, background = the rest of the window (inside the image).
- Spatial codebook (R-table): the displacement of each target descriptor from the target
  center, quantized to a ``codebook x codebook`` grid over the box, with a count per entry. It
  is kept per level-0 cell (the ``base^3`` cells before any split): finer cells share their
  parent's R-table, which bounds memory and the per-frame update to ``base^3 x K`` counts.
- Cell trust (5.7): a unique cell whose target count ratio ``(old + 1) / (new + 1)`` exceeds
  ``theta_h`` or falls below ``theta_l`` loses its target counts (it leaves the representation
  and is relearned).
- Performance measure (5.10): Lambda = sum of ``min(n_old, n_new)`` over the old unique cells'
  target counts (pooled on a coarse ``lambda_grid^3`` grid) divided by ``sum n_old``: the
  "delta" of 5.10 read as a histogram intersection, in [0, 1], low when the target is occluded.
- Update (5.11): counts, codebook and the reference vote peak blend with the learning factor
  ``Lambda ** learn_power`` (the ``k`` of 5.11, as in 4.8); no update, and ``lost``, when
  Lambda < ``occlusion``.
- Track-ability (5.2.1 with 4.3): ``(S_t - S_b) / S_x`` with ``S_t`` / ``S_b`` the box /
  surround pixels of unique cells and ``S_x`` the box pixels, on the first frame.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.kernels.color_space import rgb_bin_index
from jvtrack.kernels.histogram import weighted_histogram
from jvtrack.kernels.intensity_gradient import gradient_bin_index
from jvtrack.kernels.materialize import materialize
from jvtrack.trackers import trackability
from jvtrack.trackers.vote import cells, window
from jvtrack.trackers.vote.config import VoteConfig, VoteParams


class Counts(NamedTuple):
    """Descriptor counts of a labeled window, or the model's running means of them (F fine
    bins, C0 = ``base^3`` level-0 cells, K = ``codebook^2`` R-table entries)."""

    target: jax.Array  # (F,) float32 target descriptors per fine bin
    background: jax.Array  # (F,) float32 background descriptors per fine bin
    codebook: jax.Array  # (C0, K) float32 R-table counts per level-0 cell and entry


class PixelMaps(NamedTuple):
    """The model read on one window (N x N px)."""

    uniqueness: jax.Array  # (N, N) float32 d (5.1) of each pixel's cell
    unique: jax.Array  # (N, N) bool pixel of a unique cell (5.2), inside the image
    entries: jax.Array  # (N, N, K) float32 R-table counts of each pixel's level-0 cell
    table: cells.CellTable  # the partition the maps were read from


class Update(NamedTuple):
    """The model after 5.10, 5.7 and 5.11."""

    counts: Counts  # the blended counts, untrusted cells' target counts dropped
    performance: jax.Array  # () float32 Lambda (5.10) in [0, 1]
    lost: jax.Array  # () bool Lambda < occlusion: no update
    rate: jax.Array  # () float32 learning factor Lambda ** k (0 when lost)


def descriptors(rgb, gray, config: VoteConfig):
    """(N, N) int32 fine bin of each pixel of a (3, N, N) float32 RGB window in [0, 255]: its
    HSV, or its intensity, gradient orientation and magnitude when () bool ``gray``."""
    g = cells.fine_levels(base=config.base, depth=config.depth)

    def read(x, gray):
        return jax.lax.cond(gray,
                            lambda x: gradient_bin_index(x, bins=(g, g, g), channel_axis=0),
                            lambda x: rgb_bin_index(x, bins=(g, g, g), channel_axis=0), x)

    # read by several gathers and scatters: computed once (jvtrack.kernels.materialize)
    return materialize(read, rgb, jnp.asarray(gray, bool))


def entry_fractions(config: VoteConfig) -> np.ndarray:
    """(K, 2) float64 (dx, dy) centers of the R-table entries, as fractions of the box's (w, h)
    (in (-1/2, 1/2)); times the box's window-px size they are window px."""
    s = config.codebook
    c = (np.arange(s) + 0.5) / s - 0.5
    dx, dy = np.meshgrid(c, c, indexing="xy")
    return np.stack([dx.reshape(-1), dy.reshape(-1)], axis=1)


def learn(bins, inside, center, size, config: VoteConfig) -> Counts:
    """Counts of a window labeled by a box.

    Args:
      bins: (N, N) int32 fine bins (:func:`descriptors`); inside: (N, N) bool in-image mask.
      center: (2,) float32 box center, size: (2,) float32 box (w, h), window px.
    Returns:
      :class:`Counts`: target = in the box and the image, background = the rest of the image's
      part of the window; R-table entry of each target pixel ``floor((p - center) / size * K1 +
      K1 / 2)`` per axis (``K1 = config.codebook``), clipped to the grid.
    """
    f = cells.fine_levels(base=config.base, depth=config.depth) ** 3
    in_box = window.box_mask(center, size, config) & inside
    target = weighted_histogram(bins, in_box.astype(jnp.float32), num_bins=f)
    background = weighted_histogram(bins, (inside & ~in_box).astype(jnp.float32), num_bins=f)
    s = config.codebook
    p = jnp.arange(config.window, dtype=jnp.float32)
    kx = jnp.clip(jnp.floor((p - center[0]) / size[0] * s + s / 2.0), 0, s - 1).astype(jnp.int32)
    ky = jnp.clip(jnp.floor((p - center[1]) / size[1] * s + s / 2.0), 0, s - 1).astype(jnp.int32)
    entry = ky[:, None] * s + kx[None, :]
    level0 = jnp.asarray(cells.fine_to_level(base=config.base, depth=config.depth, level=0))[bins]
    codebook = weighted_histogram(level0 * s * s + entry, in_box.astype(jnp.float32),
                                  num_bins=config.base**3 * s * s).reshape(config.base**3, s * s)
    return Counts(target=target, background=background, codebook=codebook)


def partition(target, background, config: VoteConfig, params: VoteParams) -> cells.CellTable:
    """The non-uniform cells (5.1, 5.2) of (F,) target and background counts."""
    return cells.build_cells(target, background, base=config.base, depth=config.depth,
                             theta_u=params.theta_u, min_count=params.min_count)


def unique_cells(table: cells.CellTable, params: VoteParams):
    """(C,) bool: the partition's unique cells (5.2), uniqueness above ``theta_u``."""
    return table.leaf & (table.uniqueness > params.theta_u)


def pixel_maps(table: cells.CellTable, codebook, bins, inside, config: VoteConfig,
               params: VoteParams) -> PixelMaps:
    """The partition ``table`` and (C0, K) ``codebook`` read at each pixel of a window's (N, N)
    ``bins`` (``inside``: (N, N) bool in-image mask)."""
    d = cells.bin_uniqueness(table)[bins]
    level0 = jnp.asarray(cells.fine_to_level(base=config.base, depth=config.depth, level=0))[bins]
    return PixelMaps(uniqueness=d, unique=(d > params.theta_u) & inside,
                     entries=codebook[level0], table=table)


def intersection(reference, new, mask, config: VoteConfig):
    """Pooled intersection of (F,) target counts on the fine bins of ``mask`` (F,) bool.

    The counts are pooled onto the coarse ``lambda_grid^3`` grid (per-cell counts of a few
    descriptors are too noisy to compare one by one), and the sum of the bins' minima is
    divided by the reference's total: () float32 in [0, 1], 0 when the reference holds nothing.
    """
    g, q = cells.fine_levels(base=config.base, depth=config.depth), config.lambda_grid
    pool = lambda x: jnp.where(mask, x, 0.0).reshape(q, g // q, q, g // q, q, g // q).sum(
        axis=(1, 3, 5))
    old_c, new_c = pool(reference), pool(new)
    total = jnp.sum(old_c)
    lam = jnp.where(total > 0, jnp.sum(jnp.minimum(old_c, new_c)) / jnp.maximum(total, 1e-6), 0.0)
    return jnp.clip(lam, 0.0, 1.0)


def performance(table: cells.CellTable, target_old, target_new, config: VoteConfig,
                params: VoteParams):
    """Lambda (5.10), () float32: the :func:`intersection` of (F,) old and new target counts over
    the old unique cells (``table`` the old partition); 1 when the new box holds the same unique
    descriptors, low under occlusion or drift."""
    unique_old = unique_cells(table, params)
    return intersection(target_old, target_new, unique_old[table.cell_of_bin], config)


def untrusted(table: cells.CellTable, target_new, config: VoteConfig, params: VoteParams):
    """(C,) bool untrusted slots (5.7) of the old partition given new (F,) target counts."""
    t_new = cells.pool_levels(target_new, base=config.base, depth=config.depth)
    unique_old = unique_cells(table, params)
    ratio = (table.target + 1.0) / (t_new + 1.0)
    return unique_old & ((ratio > params.theta_h) | (ratio < params.theta_l))


def blend(old, new, rate):
    """``(1 - rate) * old + rate * new`` (5.11)."""
    return (1.0 - rate) * old + rate * new


def update(old: Counts, new: Counts, table: cells.CellTable, config: VoteConfig,
           params: VoteParams) -> Update:
    """The model after a frame: Lambda (5.10) of the ``new`` counts of the found box against
    the ``old`` model (``table`` its partition); lost when Lambda < ``occlusion``; otherwise the
    untrusted cells (5.7) lose their target counts and the counts blend with the learning
    factor ``Lambda ** learn_power`` (5.11)."""
    lam = performance(table, old.target, new.target, config, params)
    dropped = untrusted(table, new.target, config, params)
    lost = lam < params.occlusion
    rate = jnp.where(lost, 0.0, lam**params.learn_power)
    drop = jnp.where(lost, False, dropped)[table.cell_of_bin]
    counts = Counts(target=jnp.where(drop, 0.0, blend(old.target, new.target, rate)),
                    background=blend(old.background, new.background, rate),
                    codebook=blend(old.codebook, new.codebook, rate))
    return Update(counts=counts, performance=lam, lost=lost, rate=rate)


def trackability_score(table: cells.CellTable, bins, inside, size, config: VoteConfig,
                       params: VoteParams):
    """() float32 track-ability score (5.2.1 with 4.3) of the first window's (N, N) ``bins``,
    the box of (2,) window-px ``size`` at the window's center:
    :func:`jvtrack.trackers.trackability.score` of the pixels of unique cells."""
    unique = cells.bin_uniqueness(table)[bins] > params.theta_u
    in_box = window.box_mask(window.center(config), size, config)
    return trackability.score(unique & inside, in_box, inside)


__all__ = [
    "Counts",
    "PixelMaps",
    "Update",
    "blend",
    "descriptors",
    "entry_fractions",
    "intersection",
    "learn",
    "partition",
    "performance",
    "pixel_maps",
    "trackability_score",
    "unique_cells",
    "untrusted",
]
