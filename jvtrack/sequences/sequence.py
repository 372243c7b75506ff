"""The :class:`Sequence` record (where a sequence's frames are, and its ground truth) and
:class:`SequenceError`, shared by the layout, ground-truth, check and decoding modules."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class SequenceError(ValueError):
    """A sequence, its ground truth, a frame or a given box cannot be used (the message names
    the file or argument and the problem)."""


class Sequence(NamedTuple):
    """One sequence: where its frames are and its ground truth.

    Exactly one frame source is set: ``frame_paths`` (image files), ``video_path`` or
    ``frames`` (held in memory, e.g. the synthetic sequence). ``gray`` marks a gray version
    (:func:`jvtrack.sequences.gray_version`): its frames are made gray as they are decoded.
    ``tags`` are the sequence's attributes as its benchmark lists them (OTB's and UAV123's
    ``"SV"``, ``"OCC"``, ...; LaSOT's and GOT-10k's ``"class:<name>"``), ``frame_tags`` the
    per-frame ones (VOT's ``occlusion`` tags, LaSOT's ``out_of_view``, GOT-10k's ``absence``
    and ``cover``, ...), each a (T,) array (:mod:`jvtrack.sequences.datasets`).
    """

    name: str
    frame_paths: tuple[str, ...]  # (T,) image files in frame order; () for a video or in memory
    video_path: str | None  # the video file, or None
    boxes: np.ndarray  # (T, 4) float64 ground truth [x, y, w, h], 0-based px; NaN = not annotated
    frames: np.ndarray | None = None  # (T, H, W, 3) uint8 RGB in memory, or None
    gray: bool = False  # frames pass through RGB2GRAY and GRAY2RGB as they are decoded
    tags: tuple[str, ...] = ()  # the sequence's attributes, as its benchmark names them
    frame_tags: dict[str, np.ndarray] | None = None  # per-frame attributes, each (T,)

    @property
    def num_frames(self) -> int:
        return int(self.boxes.shape[0])
