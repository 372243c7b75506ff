"""Image sequences with ground truth: find them, load them, decode their frames ahead of use.

Layouts recognized by :func:`load_sequence` (a folder, or a video file):

- OTB / UAV123: ``groundtruth_rect.txt`` beside ``img/`` (images sorted by name). The file is
  1-based: 1 is subtracted from x and y.
- VOT: ``groundtruth.txt`` beside ``imgs/``, ``images/`` or ``color/`` (or the images in the
  folder itself, as in the official VOT2013-2016 packages). VOT coordinates are taken as
  0-based and nothing is subtracted: the VOT toolkit (C region code behind trax) rasterizes
  regions onto pixel indices starting at (0, 0). Checked on the shared vot15_bag: its first
  polygon drawn with cv2 on frame 1 (3x magnified) encloses the bag as annotated, though a
  one-pixel offset cannot be told apart by eye on a hand-drawn rotated box. The OpenCV
  cross-check in ``benchmarks/opencv_trackers.py`` reproduces the mean AUCs recorded in DESIGN.md
  with this reading (CSRT 0.554, KCF 0.149, MedianFlow 0.287); reading VOT as 1-based instead
  moves MedianFlow to 0.292 (vot15_bag 0.051 -> 0.076). 8-value rows (polygons) become their axis-aligned bounds, 4-value rows are
  ``x, y, w, h``.
- A plain folder of images, or a video file (frames decoded with ``cv2.VideoCapture``): a first
  box must be given; the ground truth is then that box in row 0 and NaN elsewhere.

Ground-truth rows are split on ``[,\\t ]+`` and hold 4 or 8 numbers. When the folder holds a
frame range (OTB's ``cfg.json`` ``startFrame``/``endFrame``, or a VOT ``<name>_frames.txt`` of
``first,last``; both 1-based and inclusive) the sequence is those frames, and the range must
match the number of rows; otherwise the number of images must equal the number of rows. Later
rows that are NaN or have ``w <= 0`` / ``h <= 0`` become NaN rows (not evaluated); the first box
must be valid and overlap the first frame. Every problem raises :class:`SequenceError` naming
the file.

A box given to :func:`load_sequence` replaces the folder's ground truth (track from a box of
one's choice): ``boxes`` is then that box in row 0 and NaN elsewhere.
"""
from __future__ import annotations

import collections
import concurrent.futures
import json
import queue
import re
import threading
from pathlib import Path
from typing import Iterator, NamedTuple

import cv2
import numpy as np

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")
OTB_GROUNDTRUTH = "groundtruth_rect.txt"
VOT_GROUNDTRUTH = "groundtruth.txt"
VOT_IMAGE_DIRS = ("imgs", "images", "color")
_SPLIT = re.compile(r"[,\t ]+")


class SequenceError(ValueError):
    """A sequence, its ground truth, a frame or a given box cannot be used (the message names
    the file or argument and the problem)."""


class Sequence(NamedTuple):
    """One sequence: where its frames are and its ground truth.

    Exactly one frame source is set: ``frame_paths`` (image files), ``video_path`` or
    ``frames`` (held in memory, e.g. the synthetic sequence).
    """

    name: str
    frame_paths: tuple[str, ...]  # (T,) image files in frame order; () for a video or in memory
    video_path: str | None  # the video file, or None
    boxes: np.ndarray  # (T, 4) float64 ground truth [x, y, w, h], 0-based px; NaN = not annotated
    frames: np.ndarray | None = None  # (T, H, W, 3) uint8 RGB in memory, or None

    @property
    def num_frames(self) -> int:
        return int(self.boxes.shape[0])


def _image_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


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
            values = [float(v) for v in _SPLIT.split(box.strip()) if v]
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


def read_groundtruth(path, *, one_based: bool) -> np.ndarray:
    """Read a ground-truth text file.

    Args:
      path: file with one row per frame of 4 (``x, y, w, h``) or 8 (polygon) numbers, split on
        ``[,\\t ]+``; blank lines are skipped.
      one_based: subtract 1 from x and y (OTB/UAV123 files; also files from :func:`write_boxes`).
    Returns:
      (T, 4) float64 ``[x, y, w, h]``, 0-based px; rows that are NaN or have ``w <= 0`` /
      ``h <= 0`` become NaN.
    Raises:
      SequenceError: missing or empty file, a row of the wrong length or not numeric.
    """
    path = Path(path)
    if not path.is_file():
        raise SequenceError(f"{path}: ground-truth file not found")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise SequenceError(f"{path}: ground-truth file is not text") from None
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line:
            continue
        fields = [f for f in _SPLIT.split(line) if f]
        try:
            values = [float(f) for f in fields]
        except ValueError:
            raise SequenceError(f"{path}:{lineno}: not numeric: {line!r}") from None
        if len(values) == 4:
            rows.append(values)
        elif len(values) == 8:
            xs, ys = values[0::2], values[1::2]
            rows.append([min(xs), min(ys), max(xs) - min(xs), max(ys) - min(ys)])
        else:
            raise SequenceError(f"{path}:{lineno}: expected 4 or 8 values, got {len(values)}: {line!r}")
    if not rows:
        raise SequenceError(f"{path}: ground-truth file is empty")
    boxes = np.asarray(rows, np.float64)
    if one_based:
        boxes[:, :2] -= 1.0
    invalid = ~(np.all(np.isfinite(boxes), axis=1) & (boxes[:, 2] > 0) & (boxes[:, 3] > 0))
    boxes[invalid] = np.nan
    return boxes


def write_boxes(path, boxes) -> None:
    """Write boxes in the OTB text format (1-based ``x,y,w,h``, comma separated, one row a frame).

    Each number is written as the shortest decimal that reads back to the same float64, so
    :func:`read_groundtruth` (``one_based=True``) returns the boxes exactly whenever ``x + 1`` is
    exact in float64 (always for float32 boxes, as the trackers return). NaN rows are written as
    ``NaN,NaN,NaN,NaN``.

    Args:
      path: output file (parent folders are created).
      boxes: (T, 4) float ``[x, y, w, h]``, 0-based px.
    """
    boxes = np.asarray(boxes, np.float64)
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise ValueError(f"boxes must be (T, 4); got shape {boxes.shape}")
    out = boxes.copy()
    out[:, :2] += 1.0
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = lambda v: "NaN" if np.isnan(v) else np.format_float_positional(v, trim="-")
    path.write_text("".join(",".join(fmt(v) for v in row) + "\n" for row in out))


def _frame_range(folder: Path) -> tuple[Path, int, int] | None:
    """The 1-based inclusive frame range ``(file, first, last)`` stored in the folder, if any."""
    cfg = folder / "cfg.json"
    if cfg.is_file():
        try:
            data = json.loads(cfg.read_text())
            return cfg, int(data["startFrame"]), int(data["endFrame"])
        except (ValueError, KeyError, TypeError):
            raise SequenceError(f"{cfg}: expected a JSON object with integer startFrame and endFrame") from None
    for frames_txt in sorted(folder.glob("*_frames.txt")):
        fields = [f for f in _SPLIT.split(frames_txt.read_text().strip()) if f]
        try:
            first, last = (int(f) for f in fields)
        except ValueError:
            raise SequenceError(f"{frames_txt}: expected 'first,last' frame numbers") from None
        return frames_txt, first, last
    return None


def _select_frames(images: list[Path], image_dir: Path, frame_range) -> list[Path]:
    """The images of a 1-based inclusive range: by the number in the file name when every name
    is a number (OTB's David starts at 0300.jpg), else by position."""
    range_file, first, last = frame_range
    if first < 1 or last < first:
        raise SequenceError(f"{range_file}: invalid frame range {first}..{last}")
    if all(p.stem.isdigit() for p in images):
        by_number = {int(p.stem): p for p in images}
        missing = [k for k in range(first, last + 1) if k not in by_number]
        if missing:
            raise SequenceError(
                f"{range_file}: frames {first}..{last} requested but {image_dir} lacks frame {missing[0]}"
            )
        return [by_number[k] for k in range(first, last + 1)]
    if last > len(images):
        raise SequenceError(f"{range_file}: frames {first}..{last} requested but {image_dir} has {len(images)} images")
    return images[first - 1 : last]


def _read_image(path) -> np.ndarray:
    """(H, W, 3) uint8 RGB from an image file; :class:`SequenceError` when it cannot be read."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise SequenceError(f"{path}: cannot read image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def check_first_box(box: np.ndarray, hw: tuple[int, int], source) -> None:
    """Raise :class:`SequenceError` naming ``source`` unless the (4,) box is finite, has positive
    size and overlaps an image of ``hw = (height, width)``."""
    if not (np.all(np.isfinite(box)) and box[2] > 0 and box[3] > 0):
        raise SequenceError(f"{source}: first box {box.tolist()} must be finite with positive width and height")
    x, y, w, h = box
    height, width = hw
    if x >= width or y >= height or x + w <= 0 or y + h <= 0:
        raise SequenceError(f"{source}: first box {box.tolist()} does not overlap the first frame ({width}x{height})")


def _user_boxes(box, num_frames: int) -> np.ndarray:
    boxes = np.full((num_frames, 4), np.nan)
    boxes[0] = parse_box(box)
    return boxes


def _load_video(path: Path, box) -> Sequence:
    if box is None:
        raise SequenceError(f"{path}: a video needs a first box (box=[x, y, w, h])")
    first_box = parse_box(box)  # fail on a bad box before decoding anything
    cap = cv2.VideoCapture(str(path))
    try:
        ok, first = cap.read() if cap.isOpened() else (False, None)
        if not ok:
            raise SequenceError(f"{path}: cannot read video")
        count = 1
        while cap.grab():
            count += 1
    finally:
        cap.release()
    check_first_box(first_box, first.shape[:2], path)
    return Sequence(path.stem, (), str(path), _user_boxes(first_box, count))


def _image_dir(folder: Path) -> Path:
    """Where a sequence folder keeps its images: ``img/`` (OTB), a VOT image folder, or itself."""
    for name in ("img", *VOT_IMAGE_DIRS):
        if (folder / name).is_dir():
            return folder / name
    return folder


def _load_folder(folder: Path, box) -> Sequence:
    otb, vot = folder / OTB_GROUNDTRUTH, folder / VOT_GROUNDTRUTH
    if box is not None:  # plain images, or an annotated folder tracked from a user box
        gt_file, image_dir, one_based = None, _image_dir(folder), False
    elif otb.is_file():
        gt_file, image_dir, one_based = otb, folder / "img", True
    elif vot.is_file():
        gt_file, image_dir, one_based = vot, _image_dir(folder), False
    else:
        raise SequenceError(
            f"{folder}: no ground truth ({OTB_GROUNDTRUTH} or {VOT_GROUNDTRUTH}); "
            "a plain folder of images needs a first box (box=[x, y, w, h])"
        )
    if not image_dir.is_dir():
        raise SequenceError(f"{image_dir}: image folder not found (needed beside {gt_file})")
    images = _image_files(image_dir)
    if not images:
        raise SequenceError(f"{image_dir}: no images ({', '.join(IMAGE_SUFFIXES)})")
    if gt_file is None:
        first_box = parse_box(box)
        check_first_box(first_box, _read_image(images[0]).shape[:2], images[0])
        return Sequence(folder.name, tuple(map(str, images)), None, _user_boxes(first_box, len(images)))
    boxes = read_groundtruth(gt_file, one_based=one_based)
    frame_range = _frame_range(folder)
    if frame_range is not None:
        images = _select_frames(images, image_dir, frame_range)
        if len(images) != len(boxes):
            raise SequenceError(
                f"{gt_file}: {len(boxes)} ground-truth rows but {frame_range[0].name} gives "
                f"{len(images)} frames ({frame_range[1]}..{frame_range[2]})"
            )
    elif len(images) != len(boxes):
        raise SequenceError(f"{gt_file}: {len(boxes)} ground-truth rows but {len(images)} images in {image_dir}")
    check_first_box(boxes[0], _read_image(images[0]).shape[:2], gt_file)
    return Sequence(folder.name, tuple(map(str, images)), None, boxes)


def load_sequence(path, *, box=None) -> Sequence:
    """Load one sequence (see the module docstring for the layouts and rules).

    Args:
      path: a sequence folder (OTB/UAV123, VOT, or plain images) or a video file.
      box: optional first box ``[x, y, w, h]`` (0-based px; 4 numbers or ``"x,y,w,h"``);
        required for a plain folder or a video, and replaces the ground truth otherwise.
    Returns:
      :class:`Sequence` with ``boxes`` (T, 4) float64.
    Raises:
      SequenceError: naming the file and the problem.
    """
    path = Path(path)
    if not path.exists():
        raise SequenceError(f"{path}: no such file or folder")
    if path.is_file():
        return _load_video(path, box)
    return _load_folder(path, box)


def is_sequence_folder(path) -> bool:
    """Whether ``path`` is a folder with ground truth (OTB/UAV123 or VOT)."""
    path = Path(path)
    return (path / OTB_GROUNDTRUTH).is_file() or (path / VOT_GROUNDTRUTH).is_file()


def find_sequences(paths) -> list[Sequence]:
    """Annotated sequences under the given paths.

    Args:
      paths: one path or several; each is a sequence folder or a folder of sequence folders
        (its annotated subfolders, sorted by name).
    Returns:
      the :class:`Sequence` of each, in order.
    Raises:
      SequenceError: a path is missing or holds no annotated sequence, or a sequence is bad.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    found = []
    for path in map(Path, paths):
        if not path.is_dir():
            raise SequenceError(f"{path}: not a folder")
        if is_sequence_folder(path):
            found.append(load_sequence(path))
            continue
        subs = sorted((p for p in path.iterdir() if p.is_dir() and is_sequence_folder(p)), key=lambda p: p.name)
        if not subs:
            raise SequenceError(
                f"{path}: no sequence found ({OTB_GROUNDTRUTH} or {VOT_GROUNDTRUTH} in it or in its subfolders)"
            )
        found.extend(load_sequence(p) for p in subs)
    return found


def _iter_images(paths, threads: int, prefetch: int) -> Iterator[np.ndarray]:
    pending = collections.deque()
    with concurrent.futures.ThreadPoolExecutor(max_workers=threads) as pool:
        try:
            todo = iter(paths)
            for path in todo:
                pending.append(pool.submit(_read_image, path))
                if len(pending) >= prefetch:
                    break
            while pending:
                frame = pending.popleft().result()
                for path in todo:
                    pending.append(pool.submit(_read_image, path))
                    break
                yield frame
        finally:
            for future in pending:
                future.cancel()


def _iter_video(path: str, prefetch: int) -> Iterator[np.ndarray]:
    frames: queue.Queue = queue.Queue(maxsize=prefetch)
    stop = threading.Event()
    done = object()

    def put(item) -> bool:
        while not stop.is_set():
            try:
                frames.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def decode():
        cap = cv2.VideoCapture(path)
        try:
            while True:
                ok, bgr = cap.read()
                if not ok:
                    put(done)
                    return
                if not put(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)):
                    return
        except Exception as exc:  # handed to the consumer, which raises it
            put(exc)
        finally:
            cap.release()

    worker = threading.Thread(target=decode, daemon=True)
    worker.start()
    try:
        while (item := frames.get()) is not done:
            if isinstance(item, Exception):
                raise SequenceError(f"{path}: cannot decode video: {item}")
            yield item
    finally:
        stop.set()
        worker.join()


def iter_frames(seq: Sequence, *, threads: int = 4, prefetch: int = 32) -> Iterator[np.ndarray]:
    """The frames of a sequence, decoded ahead in worker threads (cv2 releases the GIL).

    Args:
      seq: a :class:`Sequence`.
      threads: decoding threads for image files (a video decodes in one background thread).
      prefetch: frames decoded ahead of the consumer at most.
    Yields:
      (H, W, 3) uint8 RGB frames, ``seq.num_frames`` of them for image files and in-memory
      frames (a video yields what it decodes).
    Raises:
      SequenceError: an image cannot be read, or its size differs from the first frame's.
    """
    if threads < 1 or prefetch < 1:
        raise ValueError(f"threads and prefetch must be >= 1; got {threads}, {prefetch}")
    return _iter_frames(seq, threads, prefetch)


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
            raise SequenceError(f"{path}: frame size {frame.shape[:2]} differs from the first frame's {shape[:2]}")
        yield frame


def empty_frames(shape) -> np.ndarray:
    """An uninitialized uint8 array of ``shape`` whose data is 64-byte aligned.

    ``jax.device_put`` on the CPU uses such an array in place; it copies any other (measured:
    one 1440 x 960 RGB frame in 2.7 ms), and a numpy array passed to a jitted function is
    copied either way.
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
      (T, H, W, 3) uint8 RGB with T = ``seq.num_frames``, 64-byte aligned (:func:`empty_frames`)
      when decoded here.
    Raises:
      SequenceError: an unreadable image, or a video that yields fewer frames than counted.
    """
    if seq.frames is not None:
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
        raise SequenceError(f"{seq.video_path or seq.name}: decoded {count} frames, expected {seq.num_frames}")
    return out


__all__ = [
    "IMAGE_SUFFIXES",
    "Sequence",
    "SequenceError",
    "check_first_box",
    "empty_frames",
    "find_sequences",
    "is_sequence_folder",
    "iter_frames",
    "load_frames",
    "load_sequence",
    "parse_box",
    "read_groundtruth",
    "write_boxes",
]
