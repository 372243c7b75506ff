"""Re-detection of a lost target (``config.redetect_after``; not in chapter 5): the color
tracker's whole-image search of 4.2.5, read for the vote tracker's window and against its
first frame's model.

After ``redetect_after`` consecutive lost frames (Lambda < ``occlusion``, 5.10), each frame is
also read on a window ``redetect_zoom`` times wider around the last box (the box spans
``1 / redetect_zoom`` of its window px per axis). The first frame's model (its target and
background counts, its cells and R-tables: the model before any update could drift, as 4.2.5's
long-time model) votes there (5.3-5.6), and the target is found again at the vote peak when
both gates of the step pass against that model:

- the peak is at least ``theta_v`` of the first model's own peak on its first wide window (the
  reference of 5.2.2's vote gate, at the wide window's scale), and
- Lambda (5.10) of the box at the peak against the first model's target counts is at least
  ``occlusion`` (the counts of the wide window scaled by ``redetect_zoom^2``, its smaller px
  area per image px), so that a lookalike color blob that draws votes is not taken for it.

The box found keeps the last size and restarts the motion history; the model is not updated on
that frame.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jvtrack.kernels import boxes, hough
from jvtrack.trackers.vote import model, voting, window
from jvtrack.trackers.vote.config import VoteConfig, VoteParams


class Detection(NamedTuple):
    """The first model's search of a wide window."""

    center: jax.Array  # (2,) float32 (x, y) image px of the vote peak
    found: jax.Array  # () bool both gates passed
    vote: jax.Array  # () float32 peak / the first model's reference peak
    performance: jax.Array  # () float32 Lambda of the box at the peak against the first model


def wide_box(box, config: VoteConfig):
    """(4,) float32 image box whose window (:func:`window.image_box`) is ``redetect_zoom``
    times the step's window of the (4,) ``box``."""
    return boxes.scale(box, config.redetect_zoom)


def _votes(frame, box, image_hw, first: model.Counts, table, gray, config, params):
    """The first model read on the wide window of ``box``: (bins, inside, scores)."""
    rgb, inside = window.crop(frame, wide_box(box, config), image_hw, config)
    bins = model.descriptors(rgb, gray, config)
    maps = model.pixel_maps(table, first.codebook, bins, inside, config, params)
    scores = voting.scores(maps, window.box_size(box, config), config, params,
                           zoom=config.redetect_zoom)
    return bins, inside, scores


def reference(frame, box, image_hw, first: model.Counts, gray, config: VoteConfig,
              params: VoteParams):
    """() float32 the first model's vote peak on the first frame's wide window (floored at
    1e-6): the reference of the vote gate. Args as :func:`detect`."""
    table = model.partition(first.target, first.background, config, params)
    _, _, scores = _votes(frame, box, image_hw, first, table, gray, config, params)
    return jnp.maximum(hough.peak(scores).score, 1e-6)


def detect(frame, box, image_hw, first: model.Counts, ref, gray, config: VoteConfig,
           params: VoteParams) -> Detection:
    """Search the wide window of the (4,) image-px ``box`` with the ``first`` frame's model.

    Args:
      frame: (H, W, 3) uint8 RGB; image_hw: (2,) int32 real size.
      first: the first frame's :class:`~jvtrack.trackers.vote.model.Counts`.
      ref: () float32 :func:`reference`; gray: () bool the state's descriptor choice.
    Returns:
      :class:`Detection`.
    """
    table = model.partition(first.target, first.background, config, params)
    bins, inside, scores = _votes(frame, box, image_hw, first, table, gray, config, params)
    peak = hough.peak(scores)
    vote = peak.score / ref
    zoom = config.redetect_zoom
    counts = model.learn(bins, inside, peak.center, window.box_size(box, config) / zoom, config)
    lam = model.performance(table, first.target, counts.target * zoom**2, config, params)
    center = boxes.points_to_image(peak.center[None],
                                   window.image_box(wide_box(box, config), config),
                                   out_hw=(config.window, config.window))[0]
    return Detection(center=center, found=(vote >= params.theta_v) & (lam >= params.occlusion),
                     vote=vote, performance=lam)


def nothing() -> Detection:
    """The :class:`Detection` of a frame that is not searched (nothing found)."""
    zero = jnp.float32(0.0)
    return Detection(center=jnp.zeros((2,), jnp.float32), found=jnp.bool_(False), vote=zero,
                     performance=zero)


__all__ = ["Detection", "detect", "nothing", "reference", "wide_box"]
