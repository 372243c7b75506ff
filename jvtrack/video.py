"""Videos in and out: annotated videos (frames with the tracked box, and the ground truth,
drawn on them) and live sources read newest-frame-first (:class:`LiveFrames`).

MP4 is written with ``cv2.VideoWriter`` (fourcc ``mp4v``), frame by frame; GIF with OpenCV's
animation encoder (``cv2.imwriteanimation``, OpenCV >= 4.11; checked with 5.1 here), which holds
the frames in memory until written, so keep GIFs short. No other dependency. A legend in the
top-left corner names the boxes: "tracker" in red, "ground truth" in green.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import cv2
import numpy as np

from jvtrack.sequences import bgr_to_rgb

PRED_BGR = (0, 0, 255)  # tracked box: red
GT_BGR = (0, 255, 0)  # ground truth: green
LEGEND = (("tracker", PRED_BGR), ("ground truth", GT_BGR))


def _draw_legend(bgr: np.ndarray, entries) -> None:
    """A black box in the top-left corner with a color swatch and a name per (name, BGR) entry;
    text scaled with the frame (about 1/40 of its smaller side)."""
    font, scale = cv2.FONT_HERSHEY_SIMPLEX, max(0.3, min(bgr.shape[:2]) / 600)
    sizes = [cv2.getTextSize(name, font, scale, 1)[0] for name, _ in entries]
    line = max(h for _, h in sizes) + 6
    swatch = line - 4
    width = 6 + swatch + max(w for w, _ in sizes) + 4
    cv2.rectangle(bgr, (0, 0), (width, line * len(entries) + 2), (0, 0, 0), -1)
    for i, (name, color) in enumerate(entries):
        top = 2 + i * line
        cv2.rectangle(bgr, (3, top), (3 + swatch, top + swatch), color, -1)
        cv2.putText(bgr, name, (6 + swatch + 2, top + swatch), font, scale, color, 1, cv2.LINE_AA)


def _draw(frame_rgb: np.ndarray, box, gt_box, thickness: int) -> np.ndarray:
    """(H, W, 3) uint8 BGR frame with the boxes drawn (NaN boxes are skipped)."""
    bgr = cv2.cvtColor(np.ascontiguousarray(frame_rgb, np.uint8), cv2.COLOR_RGB2BGR)
    # the legend first: a box near the top-left corner stays drawn over it
    _draw_legend(bgr, LEGEND if gt_box is not None else LEGEND[:1])
    for b, color in ((gt_box, GT_BGR), (box, PRED_BGR)):
        if b is None or not np.all(np.isfinite(b)):
            continue
        x, y, w, h = (float(v) for v in b)
        # Box [x, y, w, h] covers pixels x .. x + w - 1 (pixel centers at integers).
        p0 = (int(round(x)), int(round(y)))
        p1 = (int(round(x + w - 1)), int(round(y + h - 1)))
        cv2.rectangle(bgr, p0, p1, color, thickness)
    return bgr


def write_annotated_video(path, frames: Iterable[np.ndarray], boxes, *, gt=None, fps: float = 25,
                          thickness: int = 2) -> int:
    """Write frames with boxes drawn as MP4 (``mp4v``) or, if ``path`` ends with ``.gif``, GIF.

    Args:
      path: output file, ``.mp4`` (any other suffix is written with ``mp4v`` too) or ``.gif``;
        parent folders are created.
      frames: (T, H, W, 3) uint8 RGB array, or an iterable of (H, W, 3) uint8 RGB frames.
      boxes: (T, 4) float tracked ``[x, y, w, h]``, 0-based px, drawn in red; NaN rows skipped.
      gt: optional (T, 4) ground truth drawn in green (NaN rows skipped). The legend names
        "tracker" (red), and "ground truth" (green) when ``gt`` is given.
      fps: frames per second of the output.
      thickness: line width in px.
    Returns:
      the number of frames written (``min(T, len(frames))``).
    Raises:
      ValueError: bad box shapes, no frames, frames of changing size or not (H, W, 3).
      OSError: the writer cannot be opened or fails to write.
    """
    boxes = np.asarray(boxes, np.float64)
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise ValueError(f"boxes must be (T, 4); got {boxes.shape}")
    if gt is not None:
        gt = np.asarray(gt, np.float64)
        if gt.shape != boxes.shape:
            raise ValueError(f"gt must have the shape of boxes {boxes.shape}; got {gt.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    gif = path.suffix.lower() == ".gif"
    writer, gif_frames, size, count = None, [], None, 0
    try:
        for t, frame in enumerate(frames):
            if t >= len(boxes):
                break
            frame = np.asarray(frame)
            if frame.ndim != 3 or frame.shape[2] != 3:
                raise ValueError(f"frame {t}: expected (H, W, 3) RGB, got shape {frame.shape}")
            if size is None:
                size = frame.shape[:2]
                if not gif:
                    fourcc = cv2.VideoWriter_fourcc(*"mp4v")
                    writer = cv2.VideoWriter(str(path), fourcc, float(fps), (size[1], size[0]))
                    if not writer.isOpened():
                        raise OSError(f"{path}: cannot open an mp4v video writer")
            elif frame.shape[:2] != size:
                raise ValueError(f"frame {t}: size {frame.shape[:2]} differs from the first "
                                 f"frame's {size}")
            bgr = _draw(frame, boxes[t], None if gt is None else gt[t], thickness)
            if gif:
                gif_frames.append(bgr)
            else:
                writer.write(bgr)
            count += 1
    finally:
        if writer is not None:
            writer.release()
    if count == 0:
        raise ValueError(f"{path}: no frames to write")
    if gif:
        animation = cv2.Animation()
        animation.frames = gif_frames
        animation.durations = [int(round(1000 / fps))] * len(gif_frames)
        if not cv2.imwriteanimation(str(path), animation):
            raise OSError(f"{path}: OpenCV could not write the GIF")
    return count


class LiveFrames:
    """Frames of a live source, read in a background thread; the consumer gets the newest.

    ``source``: a camera index (int), a stream URL (``rtsp://``, ``http://``, ...) or a video
    file read as a stream: paced at the file's frame rate (as a camera delivers), so a slower
    consumer misses frames as it would a camera's. The first frame is read when the source is
    opened (:attr:`first`, so a tracker can be set up and compiled on it); the thread starts
    reading the others when iteration starts. One frame is held: a frame read while the one
    before it is still unclaimed replaces it and counts in :attr:`dropped`, so memory stays one
    frame whatever the speeds. Iterating yields ``(index, frame)`` after the first: the frame's
    index in the source (0-based, counting every frame read) and (H, W, 3) uint8 RGB, in
    increasing index order, until the source ends (a camera or URL: stops delivering).

    Raises OSError when the source cannot be opened (no such camera, or one in use; an
    unreachable URL; an unreadable file) or gives no frame.
    """

    def __init__(self, source: int | str, *, pace: bool | None = None):
        self.source = source
        self._cap = cv2.VideoCapture(source)
        ok, bgr = self._cap.read() if self._cap.isOpened() else (False, None)
        if not ok:
            opened = self._cap.isOpened()
            self._cap.release()
            what = f"camera {source}" if isinstance(source, int) else str(source)
            hint = " (no such camera, or it is in use)" if isinstance(source, int) else ""
            problem = "gives no frame" if opened else f"cannot open the video source{hint}"
            raise OSError(f"{what}: {problem}")
        self.first = (0, bgr_to_rgb(bgr))  # (index, (H, W, 3) uint8 RGB)
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = fps if fps and fps > 0 else None  # frames per second the source states
        is_file = isinstance(source, str) and Path(source).is_file()
        self._pace = (is_file if pace is None else pace) and self.fps is not None
        self.read_count = 1  # frames read from the source, the first included
        self.dropped = 0  # frames replaced before they were claimed
        self._slot = None  # (index, frame) not yet claimed, or None
        self._done = False
        self._error = None
        self._stop = threading.Event()
        self._ready = threading.Condition()
        self._thread = threading.Thread(target=self._read, daemon=True)

    def _read(self) -> None:
        start = time.perf_counter()
        try:
            while not self._stop.is_set():
                ok, bgr = self._cap.read()
                if not ok:
                    break
                if self._pace:  # a file stands in for a camera: one frame per 1 / fps
                    delay = start + self.read_count / self.fps - time.perf_counter()
                    if delay > 0:
                        time.sleep(delay)
                rgb = bgr_to_rgb(bgr)
                with self._ready:
                    if self._slot is not None:
                        self.dropped += 1
                    self._slot = (self.read_count, rgb)
                    self.read_count += 1
                    self._ready.notify()
        except Exception as error:  # handed to the consumer
            self._error = error
        finally:
            with self._ready:
                self._done = True
                self._ready.notify()

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        if not self._thread.is_alive() and not self._done:
            self._thread.start()
        while True:
            with self._ready:
                self._ready.wait_for(lambda: self._slot is not None or self._done)
                item, self._slot = self._slot, None
                if item is None:
                    if self._error is not None:
                        raise OSError(f"{self.source}: cannot read the video source: "
                                      f"{self._error}")
                    return
            yield item

    def close(self) -> None:
        """Stop reading and release the source."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self._cap.release()

    def __enter__(self) -> LiveFrames:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["LiveFrames", "write_annotated_video"]
