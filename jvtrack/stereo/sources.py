"""Stereo inputs for ``jvtrack stereo track``: two videos, two image folders or two live cameras.

Each side is a video file, a folder of images (sorted by name) or a camera index (``0``,
``1``: a live ``cv2.VideoCapture``); a camera and a file together are refused. Iterating a
``StereoSource`` gives ``StereoPair``s of (H, W, 3) uint8 RGB frames.

- Files are decoded ahead in background threads, one per camera (``jvtrack.sequences.
  iter_frames``: a video in one thread, a folder's images in a pool of ``FOLDER_THREADS``),
  up to ``prefetch`` frames ahead, so that tracking overlaps decoding. Their capture time is
  unknown (NaN; ``stereo track --fps`` gives t = frame / fps). Left and right of different
  counted lengths are an error; when one side ends before the other (an uncounted length),
  the pairs stop with the shorter and ``ended`` says which side ended.
- Two cameras are read by one capture thread: ``grab()`` on each, then ``retrieve()`` on each
  (the two exposures as close in time as the drivers allow), capture time = ``time.time()``
  when both grabs have returned (Unix time, s; a grab returns once its camera's frame is in).
  The dropped-frame policy: when either camera's grab or retrieve fails, the pair is dropped
  whole (the other camera's frame is discarded, never paired with a later frame of the
  first), its index is used up (so ``frame`` in traj.csv skips it) and the failing side is
  counted in ``dropped``. After
  ``MAX_DROPS_IN_A_ROW`` dropped pairs in a row the stream ends (``ended`` names the camera),
  as it does when a camera is unplugged.

Problems are ValueError / FileNotFoundError naming the side and the cause: a missing path, a
video that cannot be read, a camera that cannot be opened, left and right of different lengths
or frame sizes.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np

from jvtrack.sequences import IMAGE_SUFFIXES, Sequence, bgr_to_rgb, in_background, iter_frames

SIDES = ("left", "right")
PREFETCH = 8  # frames (pairs, for cameras) decoded ahead of the tracker
FOLDER_THREADS = 2  # decoding threads per image folder
MAX_DROPS_IN_A_ROW = 30  # dropped camera pairs in a row that end the stream


class StereoPair(NamedTuple):
    """One stereo pair of an input."""

    left: np.ndarray  # (H, W, 3) uint8 RGB
    right: np.ndarray  # (H, W, 3) uint8 RGB
    index: int  # the pair's index in the input, from 0 (a dropped pair's index is skipped)
    capture_time: float  # Unix time both cameras' grabs returned, s; NaN for files


def is_camera(spec) -> bool:
    """Whether an input spec is a camera index (digits only)."""
    return str(spec).isdigit()


def _file_frames(spec, side, prefetch):
    """(frames iterator, length or None) of a video file or an image folder."""
    path = Path(spec)
    if not path.exists():
        raise FileNotFoundError(f"{side}: no such file or folder: {path}")
    if path.is_dir():
        images = tuple(str(p) for p in sorted(path.iterdir())
                       if p.suffix.lower() in IMAGE_SUFFIXES)
        if not images:
            raise ValueError(f"{side}: no images in folder {path}")
        seq = Sequence(side, images, None, np.full((len(images), 4), np.nan))
        return iter_frames(seq, threads=FOLDER_THREADS, prefetch=prefetch), len(images)
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise ValueError(f"{side}: cannot read video {path}")
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()
    seq = Sequence(side, (), str(path), np.full((max(n, 0), 4), np.nan))
    return iter_frames(seq, prefetch=prefetch), (n if n > 0 else None)


def _open_camera(spec, side):
    cap = cv2.VideoCapture(int(spec))
    if not cap.isOpened():
        cap.release()
        raise ValueError(f"{side}: camera {spec} cannot be opened")
    return cap


def _retrieve(cap):
    """The grabbed frame of a capture as RGB, or None when it cannot be retrieved."""
    ok, bgr = cap.retrieve()
    return bgr_to_rgb(bgr) if ok and bgr is not None else None


class StereoSource:
    """Paired frames from two inputs (module docstring), checked to match (length when known,
    frame size, the calibration's ``image_size`` (w, h) when given).

    Attributes: ``length`` (pairs, None when not known), ``size`` (w, h), ``dropped_pairs``
    (camera pairs dropped), ``dropped`` ({"left", "right"}: of those, the pairs that side
    failed; both when both did), ``ended`` (None, or why the stream stopped before its
    inputs' ends).
    """

    def __init__(self, left: str, right: str, *, image_size=None, prefetch: int = PREFETCH):
        cameras = [is_camera(left), is_camera(right)]
        if cameras[0] != cameras[1]:
            cam, other = ("left", "right") if cameras[0] else ("right", "left")
            raise ValueError(f"{cam} is a camera index but {other} is a file or folder: give "
                             "two cameras or two recordings")
        if cameras[0]:
            caps = []
            try:
                for spec, side in zip((left, right), SIDES):
                    caps.append(_open_camera(spec, side))
            except ValueError:
                for cap in caps:
                    cap.release()
                raise
            self._start_cameras(caps, prefetch)
        else:
            self._start_files((left, right), prefetch)
        self._check(image_size)

    @classmethod
    def from_captures(cls, left_cap, right_cap, *, image_size=None, prefetch: int = PREFETCH):
        """The source of two opened camera captures (objects with ``grab()``, ``retrieve()``
        -> (ok, BGR frame) and ``release()``, as ``cv2.VideoCapture``), released by
        ``close()``."""
        self = cls.__new__(cls)
        self._start_cameras([left_cap, right_cap], prefetch)
        self._check(image_size)
        return self

    # ---- files: one decoding thread (pool) per side ----

    def _start_files(self, specs, prefetch):
        self.dropped, self.dropped_pairs, self.ended = {s: 0 for s in SIDES}, 0, None
        self._iters = []
        lengths = []
        try:
            for spec, side in zip(specs, SIDES):
                frames, n = _file_frames(spec, side, prefetch)
                self._iters.append(frames)
                lengths.append(n)
            nl, nr = lengths
            if nl is not None and nr is not None and nl != nr:
                raise ValueError(f"left has {nl} frames but right has {nr}")
            firsts = [next(it, None) for it in self._iters]
            for first, spec, side in zip(firsts, specs, SIDES):
                if first is None:
                    raise ValueError(f"{side}: cannot read a frame from {spec}")
        except BaseException:
            self.close()
            raise
        self.length = nl if nl is not None else nr
        self._first = StereoPair(*firsts, 0, math.nan)
        self._rest = self._file_pairs()

    def _file_pairs(self):
        index = 1
        while True:
            frames = [next(it, None) for it in self._iters]
            if frames[0] is None and frames[1] is None:
                return
            if frames[0] is None or frames[1] is None:
                short = SIDES[0] if frames[0] is None else SIDES[1]
                self.ended = (f"{short} ended after {index} frames, the other side has more: "
                              f"{index} pairs")
                return
            yield StereoPair(*frames, index, math.nan)
            index += 1

    # ---- cameras: one capture thread, grab() both then retrieve() both ----

    def _start_cameras(self, caps, prefetch):
        self.dropped, self.dropped_pairs, self.ended = {s: 0 for s in SIDES}, 0, None
        self._iters, self.length = [], None
        self._caps = caps
        pairs = in_background(self._grab_pairs, prefetch)
        self._iters = [pairs]
        try:
            self._first = next(pairs, None)
            if self._first is None:
                raise ValueError(f"the cameras delivered no pair: {self.ended}")
        except BaseException:
            self.close()
            raise
        self._rest = pairs

    def _grab_pairs(self):
        """StereoPairs from the cameras, in the capture thread (module docstring's policy)."""
        index, in_a_row = 0, 0
        try:
            while True:
                grabbed = [bool(cap.grab()) for cap in self._caps]
                t = time.time()  # grab() returns once its camera's frame is in
                if all(grabbed):
                    frames = [_retrieve(cap) for cap in self._caps]
                    failed = [s for s, f in zip(SIDES, frames) if f is None]
                else:  # the other camera's grabbed frame is left unread
                    failed = [s for s, g in zip(SIDES, grabbed) if not g]
                if not failed:
                    in_a_row = 0
                    yield StereoPair(frames[0], frames[1], index, t)
                else:
                    for side in failed:
                        self.dropped[side] += 1
                    self.dropped_pairs += 1
                    in_a_row += 1
                    if in_a_row >= MAX_DROPS_IN_A_ROW:
                        self.ended = (f"the {' and '.join(failed)} camera delivered no frame "
                                      f"for {in_a_row} pairs in a row")
                        return
                index += 1
        finally:
            for cap in self._caps:
                cap.release()

    # ----

    def _check(self, image_size):
        hl, hr = self._first.left.shape, self._first.right.shape
        try:
            if hl != hr:
                raise ValueError(f"left frames are {hl[1]}x{hl[0]} but right frames are "
                                 f"{hr[1]}x{hr[0]}")
            if image_size is not None and tuple(image_size) != (hl[1], hl[0]):
                raise ValueError(f"frames are {hl[1]}x{hl[0]} but the calibration is for "
                                 f"{image_size[0]}x{image_size[1]}")
        except ValueError:
            self.close()
            raise
        self.size = (hl[1], hl[0])

    def __iter__(self):
        yield self._first
        for pair in self._rest:
            if pair.left.shape != pair.right.shape or pair.left.shape != self._first.left.shape:
                raise ValueError(f"pair {pair.index}: frame sizes {pair.left.shape[:2]} and "
                                 f"{pair.right.shape[:2]} differ from the first pair's "
                                 f"{self._first.left.shape[:2]}")
            yield pair

    def close(self):
        """Stop the decoding / capture threads (cameras are released by theirs)."""
        for it in self._iters:
            it.close()
        self._iters = []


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
