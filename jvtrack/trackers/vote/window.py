"""The vote tracker's search window (5.3.1: 2.8 times the box), with static geometry.

Every frame works on a window ``config.window_ratio`` times the previous box per axis, centered
on the previous center and resampled to ``N x N`` px (``N = config.window``), so the target box
always spans ``B = config.box_px = N / window_ratio`` window px per axis and all window shapes
are static. Window px are the unit of the model's geometry (codebook, votes, confidence map,
candidate boxes); x and y scale differently when the box is not square.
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


def image_box(box, config: VoteConfig):
    """(4,) float32 window ``[x, y, w, h]`` in image px: ``window_ratio`` x the box, same
    center."""
    return boxes.scale(box, config.window_ratio)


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


__all__ = ["box_mask", "center", "crop", "image_box"]
