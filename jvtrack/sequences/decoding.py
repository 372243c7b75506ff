"""Frames of a sequence decoded ahead of use: image files in a thread pool, a video in one
background thread (cv2 releases the GIL while it decodes; :func:`in_background`, also the
stereo cameras' capture thread), into 64-byte aligned arrays that ``jax.device_put`` reads in
place."""
from __future__ import annotations

import collections
import concurrent.futures
import queue
import threading
from collections.abc import Callable, Iterator
from typing import NamedTuple

import cv2
import numpy as np

from jvtrack.sequences.gray import gray_frame
from jvtrack.sequences.sequence import Sequence, SequenceError


def read_image(path) -> np.ndarray:
    """(H, W, 3) uint8 RGB from an image file (64-byte aligned); :class:`SequenceError` when it
    cannot be read."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise SequenceError(f"{path}: cannot read image")
    return bgr_to_rgb(bgr)


def bgr_to_rgb(bgr: np.ndarray) -> np.ndarray:
    """A cv2 (H, W, 3) BGR frame as RGB in a new 64-byte aligned array (:func:`empty_frames`),
    which ``jax.device_put`` uses in place (an unaligned one it copies: ~0.5 ms of CPU at
    1280 x 720)."""
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB, dst=empty_frames(bgr.shape))


def _iter_images(paths, threads: int, prefetch: int) -> Iterator[np.ndarray]:
    pending = collections.deque()
    with concurrent.futures.ThreadPoolExecutor(max_workers=threads) as pool:
        try:
            todo = iter(paths)
            for path in todo:
                pending.append(pool.submit(read_image, path))
                if len(pending) >= prefetch:
                    break
            while pending:
                frame = pending.popleft().result()
                for path in todo:
                    pending.append(pool.submit(read_image, path))
                    break
                yield frame
        finally:
            for future in pending:
                future.cancel()


def in_background(produce: Callable[[], Iterator], prefetch: int) -> Iterator:
    """The items of ``produce()`` (a generator function), produced in a background thread.

    The thread runs up to ``prefetch`` items ahead of the consumer (cv2's decoding and a
    camera's ``grab()`` release the GIL, so they overlap the consumer's work); an exception in
    ``produce`` is raised in the consumer as it is. Closing the returned generator (or
    leaving it unfinished and dropped) stops the thread.
    """
    if prefetch < 1:
        raise ValueError(f"prefetch must be >= 1; got {prefetch}")
    return _background(produce, prefetch)


def _background(produce, prefetch):
    items: queue.Queue = queue.Queue(maxsize=prefetch)
    stop = threading.Event()
    done = object()

    def put(item) -> bool:
        while not stop.is_set():
            try:
                items.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def work():
        produced = produce()
        try:
            for item in produced:
                if not put(item):
                    return
        except Exception as exc:  # handed to the consumer, which raises it
            put(_Failure(exc))
            return
        finally:
            produced.close()  # its own cleanup (a capture released) runs in this thread
        put(done)

    worker = threading.Thread(target=work, daemon=True)
    worker.start()
    try:
        while (item := items.get()) is not done:
            if isinstance(item, _Failure):
                raise item.exc
            yield item
    finally:
        stop.set()
        worker.join()


class _Failure(NamedTuple):
    exc: Exception


def _iter_video(path: str, prefetch: int) -> Iterator[np.ndarray]:
    def decode():
        cap = cv2.VideoCapture(path)
        try:
            while True:
                ok, bgr = cap.read()
                if not ok:
                    return
                yield bgr_to_rgb(bgr)
        finally:
            cap.release()

    try:
        yield from in_background(decode, prefetch)
    except SequenceError:
        raise
    except Exception as exc:
        raise SequenceError(f"{path}: cannot decode video: {exc}") from exc


def iter_frames(seq: Sequence, *, threads: int = 4, prefetch: int = 32) -> Iterator[np.ndarray]:
    """The frames of a sequence, decoded ahead in worker threads (cv2 releases the GIL).

    Args:
      seq: a :class:`Sequence`.
      threads: decoding threads for image files (a video decodes in one background thread).
      prefetch: frames decoded ahead of the consumer at most.
    Yields:
      (H, W, 3) uint8 RGB frames, ``seq.num_frames`` of them for image files and in-memory
      frames (a video yields what it decodes); for a gray version (``seq.gray``) each passed
      through :func:`jvtrack.sequences.gray_frame`.
    Raises:
      SequenceError: an image cannot be read, or its size differs from the first frame's.
    """
    if threads < 1 or prefetch < 1:
        raise ValueError(f"threads and prefetch must be >= 1; got {threads}, {prefetch}")
    frames = _iter_frames(seq, threads, prefetch)
    return map(gray_frame, frames) if seq.gray else frames


def _iter_frames(seq: Sequence, threads: int, prefetch: int) -> Iterator[np.ndarray]:
    if seq.frames is not None:
        yield from seq.frames
        return
    if seq.video_path is not None:
        yield from _iter_video(seq.video_path, prefetch)
        return
    shape = None
    for path, frame in zip(seq.frame_paths, _iter_images(seq.frame_paths, threads, prefetch)):
        if shape is None:
            shape = frame.shape
        elif frame.shape != shape:
            raise SequenceError(f"{path}: frame size {frame.shape[:2]} differs from the first "
                                f"frame's {shape[:2]}")
        yield frame


def empty_frames(shape) -> np.ndarray:
    """An uninitialized uint8 array of ``shape`` whose data is 64-byte aligned.

    ``jax.device_put`` on the CPU uses such an array in place; it copies any other (for large
    frames the copy can cost more than tracking them), and a numpy array passed to a jitted
    function is copied either way.
    """
    size = int(np.prod(shape))
    raw = np.empty(size + 64, np.uint8)
    start = (-raw.ctypes.data) % 64
    return raw[start:start + size].reshape(shape)


def load_frames(seq: Sequence, *, threads: int = 4) -> np.ndarray:
    """All frames of a sequence in memory.

    Args:
      seq: a :class:`Sequence`.
      threads: decoding threads.
    Returns:
      (T, H, W, 3) uint8 RGB with T = ``seq.num_frames`` (gray for a gray version), 64-byte
      aligned (:func:`empty_frames`) when decoded here; in-memory frames of a sequence that is
      not a gray version are returned as they are.
    Raises:
      SequenceError: an unreadable image, or a video that yields fewer frames than counted.
    """
    if seq.frames is not None and not seq.gray:
        return np.asarray(seq.frames, np.uint8)
    out = None
    count = 0
    for count, frame in enumerate(iter_frames(seq, threads=threads), start=1):
        if out is None:
            out = empty_frames((seq.num_frames, *frame.shape))
        if count > seq.num_frames:
            break
        out[count - 1] = frame
    if count < seq.num_frames:
        raise SequenceError(f"{seq.video_path or seq.name}: decoded {count} frames, expected "
                            f"{seq.num_frames}")
    return out
