"""The vote tracker's search window (5.3.1: 2.8 times the box), with static geometry.

Every frame works on a window around the previous box, centered on its center and resampled to
``N x N`` px (``N = config.window``), so all window shapes are static and the target box always
spans ``B^2`` window px of area (``B = config.box_px = N / window_ratio``). Two readings of
5.3.1's "2.8 times the box":

- per axis (``config.isotropic=False``): the window is ``window_ratio`` times the box's width
  and height, and the box is stretched to ``B x B`` window px (x and y scale differently when
  the box is not square);
- isotropic (``config.isotropic=True``): the window is a square of ``window_ratio`` times the
  box's geometric-mean side ``sqrt(w h)``, resampled with one scale for both axes, so the box
  keeps its aspect: ``B * (w, h) / sqrt(w h)`` window px (DSST's and CSRT's canonical template
  area, their fixed area with the aspect kept).

Window px are the unit of the model's geometry (codebook, votes, confidence map, candidate
boxes); :func:`box_size` is the box's size in them.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jvtrack.kernels import boxes
from jvtrack.kernels.crops import crop_resize
from jvtrack.trackers.vote.config import VoteConfig


def center(config: VoteConfig) -> jax.Array:
    """(2,) float32 (x, y) window px of the window's center (where the previous box's is)."""
    return jnp.full((2,), (config.window - 1) / 2.0, jnp.float32)


def _aspect(box):
    """(2,) float32 ``(w, h) / sqrt(w h)`` of a (4,) box (1, 1 for a square)."""
    wh = jnp.asarray(box, jnp.float32)[2:]
    return wh / jnp.sqrt(wh[0] * wh[1])


def image_box(box, config: VoteConfig):
    """(4,) float32 window ``[x, y, w, h]`` in image px, same center as the (4,) ``box``:
    ``window_ratio`` x the box per axis, or, ``isotropic``, a square ``window_ratio`` x
    ``sqrt(w h)`` a side."""
    factor = config.window_ratio / _aspect(box) if config.isotropic else config.window_ratio
    return boxes.scale(box, factor)


def box_size(box, config: VoteConfig) -> jax.Array:
    """(2,) float32 (w, h) window px of the (4,) image-px ``box`` in its own window: ``(B, B)``
    per axis, ``B * (w, h) / sqrt(w h)`` when ``isotropic``."""
    if config.isotropic:
        return config.box_px * _aspect(box)
    return jnp.full((2,), config.box_px, jnp.float32)


def crop(frame, box, image_hw, config: VoteConfig):
    """The window around ``box``.

    Args:
      frame: (H, W, 3) uint8 RGB; box: (4,) float32 image px; image_hw: (2,) int32.
    Returns:
      (3, N, N) float32 RGB in [0, 255] resampled to N = ``config.window`` px, and its (N, N)
      bool mask of the pixels inside the image.
    """
    return crop_resize(frame, image_box(box, config), out_hw=(config.window, config.window),
                       image_hw=image_hw, channels_first=True)


def box_mask(box_center, size, config: VoteConfig):
    """(N, N) bool: window pixels of the box of (2,) ``box_center`` and (2,) ``size`` (window
    px)."""
    return boxes.mask(boxes.from_center(box_center, size), shape=(config.window, config.window))


__all__ = ["box_mask", "box_size", "center", "crop", "image_box"]
