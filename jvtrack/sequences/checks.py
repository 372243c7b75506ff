"""Checks of boxes given by a user or read from a file: 4 finite numbers of positive size that
overlap the first frame. Each problem raises :class:`SequenceError` naming the box's source."""
from __future__ import annotations

import numpy as np

from jvtrack.sequences.groundtruth import SEPARATORS
from jvtrack.sequences.sequence import SequenceError


def parse_box(box, *, name: str = "box") -> np.ndarray:
    """A user-given box as ``(4,)`` float64 ``[x, y, w, h]``, 0-based px.

    Args:
      box: 4 numbers, or a string ``"x,y,w,h"`` (separated by commas, tabs or spaces).
      name: what to call the box in the error message.
    Raises:
      SequenceError: not 4 finite numbers, or ``w <= 0`` / ``h <= 0``.
    """
    try:
        if isinstance(box, str):
            values = [float(v) for v in SEPARATORS.split(box.strip()) if v]
        else:
            values = [float(v) for v in np.asarray(box, dtype=np.float64).reshape(-1)]
    except (TypeError, ValueError):
        raise SequenceError(f"{name} must be 4 numbers x,y,w,h; got {box!r}") from None
    arr = np.asarray(values, np.float64)
    if arr.shape != (4,) or not np.all(np.isfinite(arr)):
        raise SequenceError(f"{name} must be 4 finite numbers x,y,w,h; got {box!r}")
    if arr[2] <= 0 or arr[3] <= 0:
        raise SequenceError(f"{name} must have positive width and height; got {box!r}")
    return arr


def check_first_box(box: np.ndarray, hw: tuple[int, int], source) -> None:
    """Raise :class:`SequenceError` naming ``source`` unless the (4,) box is finite, has positive
    size and overlaps an image of ``hw = (height, width)``."""
    if not (np.all(np.isfinite(box)) and box[2] > 0 and box[3] > 0):
        raise SequenceError(
            f"{source}: first box {box.tolist()} must be finite with positive width and height")
    x, y, w, h = box
    height, width = hw
    if x >= width or y >= height or x + w <= 0 or y + h <= 0:
        raise SequenceError(f"{source}: first box {box.tolist()} does not overlap the first frame "
                            f"({width}x{height})")

