"""Vote reliability for deforming targets (``config.vote_reliability``; not in chapter 5): each
feature's votes weighed by how well they have agreed with the found center.

The R-table of 5.2.2 assumes a rigid target: a descriptor seen at a displacement from the center
on the first frames votes for that displacement again. On a walking person the torso keeps it
and the limbs do not. The reading chosen here: a feature is a level-0 cell (the unit that owns
an R-table, :mod:`~jvtrack.trackers.vote.model`), and its reliability ``r`` in [0, 1] (1 on the
first frame) is a running mean of its agreement with the center the step chose:

- a pixel's agreement is the confidence of 5.8 with its cell's R-table entries weighed by their
  share, as its votes are (5.3): ``max_k (n_k / max_j n_j) exp(-dist_k^2 / (2 sigma^2))``, with
  ``dist_k`` the distance of the pixel's displacement from the found center to entry ``k``'s
  rectangle (:func:`jvtrack.trackers.vote.search.entry_distances`) and ``sigma`` the
  confidence map's; 1 when the pixel sits where its cell's strongest entry says it should,
  near 0 when it sits where its cell has no (or only a stale, faded) entry;
- a cell's agreement is the mean over its pixels that vote (of unique cells, in the image);
- ``r`` blends towards it with the learning factor of 5.11 (``Lambda ** k``: 0 on frames Lambda
  calls lost, so only trusted frames teach it), and cells without voting pixels keep theirs;
- each pixel's votes are multiplied by its cell's ``r`` (:func:`of_pixels`).

A limb's pixels move against the center between frames, so they fall where their cell's fresh
entries are not, and its cell loses its say; a rigid part's pixels keep their entries. The
agreement is read with the R-tables before this frame's update (what the votes used).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jvtrack.kernels.histogram import weighted_histogram
from jvtrack.trackers.vote import cells, model, search
from jvtrack.trackers.vote.config import VoteConfig, VoteParams


def initial(config: VoteConfig) -> jax.Array:
    """(C0,) float32 ones, C0 = ``base^3`` level-0 cells (zero-length without
    ``config.vote_reliability``)."""
    return jnp.ones((config.base**3 if config.vote_reliability else 0,), jnp.float32)


def _level0(bins, config: VoteConfig):
    """(N, N) int32 level-0 cell of each pixel's fine bin."""
    return jnp.asarray(cells.fine_to_level(base=config.base, depth=config.depth, level=0))[bins]


def of_pixels(reliability, bins, config: VoteConfig):
    """(N, N) float32 reliability of each pixel's level-0 cell ((C0,) ``reliability``, (N, N)
    int32 fine ``bins``)."""
    return reliability[_level0(bins, config)]


def agreement(maps: model.PixelMaps, center, size, config: VoteConfig, params: VoteParams):
    """(N, N) float32 agreement in [0, 1] of each pixel's R-table entries with the window-px (2,)
    ``center`` of a box of (2,) window-px ``size`` (the module docstring; 0 for pixels that do
    not vote)."""
    dist2 = search.entry_distances(center, size, config)  # (N, N, K)
    strongest = jnp.max(maps.entries, axis=-1, keepdims=True)
    share = maps.entries / jnp.maximum(strongest, 1e-6)
    sigma = params.conf_sigma * config.box_px
    best = jnp.max(share * jnp.exp(-dist2 / (2.0 * sigma**2)), axis=-1)
    return jnp.where(maps.unique, best, 0.0)


def update(reliability, maps: model.PixelMaps, bins, center, size, rate, config: VoteConfig,
           params: VoteParams):
    """(C0,) float32 reliability after a frame: each level-0 cell with voting pixels blends
    towards their mean :func:`agreement` with the found (2,) ``center`` and ``size`` (window px)
    at () ``rate`` (5.11's learning factor); the others keep theirs."""
    c0 = config.base**3
    level0 = _level0(bins, config)
    per_pixel = jnp.stack([maps.unique.astype(jnp.float32),
                           agreement(maps, center, size, config, params)], axis=-1)
    voters, agreed = weighted_histogram(level0, per_pixel, num_bins=c0).T
    mean = agreed / jnp.maximum(voters, 1.0)
    return jnp.where(voters > 0, model.blend(reliability, mean, rate), reliability)


__all__ = ["agreement", "initial", "of_pixels", "update"]
