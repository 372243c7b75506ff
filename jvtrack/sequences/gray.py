"""Gray versions of sequences: every frame through ``cv2.COLOR_RGB2GRAY`` and back to three
equal channels (``cv2.COLOR_GRAY2RGB``), the ground truth unchanged.

A gray version is how a tracker meets surveillance, night and thermal footage, whose frames carry
intensity only, while its input stays (H, W, 3) uint8 RGB. The intensity is OpenCV's
``Y = 0.299 R + 0.587 G + 0.114 B``, rounded to uint8; each channel of the result holds it.
"""
from __future__ import annotations

import cv2
import numpy as np

from jvtrack.sequences.sequence import Sequence

GRAY_SUFFIX = ":gray"  # a gray version's name is its original's name followed by this


def gray_frame(frame: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> (H, W, 3) uint8 with R = G = B = cv2's gray of the frame."""
    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(f"a frame must be (H, W, 3) uint8 RGB; got {frame.shape} {frame.dtype}")
    return cv2.cvtColor(cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY), cv2.COLOR_GRAY2RGB)


def gray_version(seq: Sequence) -> Sequence:
    """The gray version of ``seq``: named ``seq.name + ":gray"``, the same frame source and
    ground truth, its frames passed through :func:`gray_frame` as they are decoded
    (:func:`jvtrack.sequences.iter_frames`, :func:`jvtrack.sequences.load_frames`)."""
    if seq.gray:
        raise ValueError(f"{seq.name} is already a gray version")
    return seq._replace(name=seq.name + GRAY_SUFFIX, gray=True)


def original_name(name: str) -> str:
    """The name of the sequence a gray version was made from (``"Girl:gray"`` -> ``"Girl"``);
    any other name unchanged."""
    return name.removesuffix(GRAY_SUFFIX)
