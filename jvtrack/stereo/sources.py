"""Stereo inputs for ``jvtrack stereo track``: two videos, two image folders or two live cameras.

Each side is a video file, a folder of images (sorted by name) or a camera index (``0``,
``1``: a live ``cv2.VideoCapture``). Frames come out as (H, W, 3) uint8 RGB pairs. Problems
are ValueError / FileNotFoundError naming the side and the cause: a missing path, a video that
cannot be read, left and right of different lengths or frame sizes.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from jvtrack.sequences import IMAGE_SUFFIXES


class _Source:
    def __init__(self, spec: str, side: str):
        self.spec, self.side = str(spec), side
        self.images, self.cap, self.length, self.first = None, None, None, None
        if self.spec.isdigit():
            self.cap = cv2.VideoCapture(int(self.spec))
            if not self.cap.isOpened():
                raise ValueError(f"{side}: camera {self.spec} cannot be opened")
        else:
            path = Path(self.spec)
            if not path.exists():
                raise FileNotFoundError(f"{side}: no such file or folder: {path}")
            if path.is_dir():
                self.images = sorted(p for p in path.iterdir()
                                     if p.suffix.lower() in IMAGE_SUFFIXES)
                if not self.images:
                    raise ValueError(f"{side}: no images in folder {path}")
                self.length = len(self.images)
            else:
                self.cap = cv2.VideoCapture(str(path))
                if not self.cap.isOpened():
                    raise ValueError(f"{side}: cannot read video {path}")
                n = int(self.cap.get(cv2.CAP_PROP_FRAME_COUNT))
                self.length = n if n > 0 else None
        self.first = self._read(0)
        if self.first is None:
            raise ValueError(f"{side}: cannot read a frame from {self.spec}")

    def _read(self, i):
        if self.images is not None:
            if i >= len(self.images):
                return None
            bgr = cv2.imread(str(self.images[i]), cv2.IMREAD_COLOR)
            if bgr is None:
                raise ValueError(f"{self.side}: cannot read image {self.images[i]}")
        else:
            ok, bgr = self.cap.read()
            if not ok:
                return None
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def frames(self):
        yield self.first
        i = 1
        while True:
            f = self._read(i)
            if f is None:
                return
            yield f
            i += 1

    def close(self):
        if self.cap is not None:
            self.cap.release()


class StereoSource:
    """Paired frames from two sources, checked to match (length when known, frame size)."""

    def __init__(self, left: str, right: str, *, image_size=None):
        self.left = _Source(left, "left")
        self.right = _Source(right, "right")
        hl, hr = self.left.first.shape, self.right.first.shape
        if hl != hr:
            raise ValueError(f"left frames are {hl[1]}x{hl[0]} but right frames are "
                             f"{hr[1]}x{hr[0]}")
        nl, nr = self.left.length, self.right.length
        if nl is not None and nr is not None and nl != nr:
            raise ValueError(f"left has {nl} frames but right has {nr}")
        if image_size is not None and tuple(image_size) != (hl[1], hl[0]):
            raise ValueError(f"frames are {hl[1]}x{hl[0]} but the calibration is for "
                             f"{image_size[0]}x{image_size[1]}")
        self.length = nl if nl is not None else nr
        self.size = (hl[1], hl[0])

    def __iter__(self):
        for i, (a, b) in enumerate(zip(self.left.frames(), self.right.frames())):
            if a.shape != b.shape:
                raise ValueError(f"pair {i}: left and right frames differ in size")
            yield a, b
        # zip stops at the shorter stream: a live or uncounted source can end early

    def close(self):
        self.left.close()
        self.right.close()


def write_video(path, frames, *, fps=30.0, fourcc="mp4v"):
    """Write (T, H, W, 3) uint8 RGB frames (or an iterable) as a video with the codec
    ``fourcc`` (cv2.VideoWriter's; "mp4v": MPEG-4 part 2, lossy). Returns the number of frames
    written; OSError when the writer cannot be opened."""
    writer, count = None, 0
    try:
        for f in frames:
            if writer is None:
                h, w = f.shape[:2]
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h))
                if not writer.isOpened():
                    raise OSError(f"{path}: cannot open a {fourcc!r} video writer")
            writer.write(cv2.cvtColor(np.ascontiguousarray(f), cv2.COLOR_RGB2BGR))
            count += 1
    finally:
        if writer is not None:
            writer.release()
    return count
