"""Sequence layouts: find a sequence's frames and ground truth in a folder or a video file.

Layouts recognized by :func:`load_sequence`:

- OTB / UAV123: ``groundtruth_rect.txt`` beside ``img/`` (images sorted by name). The file is
  1-based: 1 is subtracted from x and y.
- VOT: ``groundtruth.txt`` beside ``imgs/``, ``images/`` or ``color/`` (or the images in the
  folder itself, as in the official VOT2013-2016 packages). VOT coordinates are taken as
  0-based and nothing is subtracted: the VOT toolkit (C region code behind trax) rasterizes
  regions onto pixel indices starting at (0, 0) (the check behind this reading: decision record
  "VOT ground truth is 0-based"). 8-value rows (polygons) become their axis-aligned bounds,
  4-value rows are ``x, y, w, h``.
- A plain folder of images, or a video file (frames decoded with ``cv2.VideoCapture``): a first
  box must be given; the ground truth is then that box in row 0 and NaN elsewhere.

When the folder holds a frame range (OTB's ``cfg.json`` ``startFrame``/``endFrame``, or a VOT
``<name>_frames.txt`` of ``first,last``; both 1-based and inclusive) the sequence is those
frames, and the range must match the number of ground-truth rows; otherwise the number of images
must equal the number of rows. Later rows that are NaN or have ``w <= 0`` / ``h <= 0`` become NaN
rows (not evaluated); the first box must be valid and overlap the first frame. Every problem
raises :class:`SequenceError` naming the file.

A box given to :func:`load_sequence` replaces the folder's ground truth (track from a box of
one's choice): ``boxes`` is then that box in row 0 and NaN elsewhere.
"""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from jvtrack.sequences.checks import check_first_box, parse_box
from jvtrack.sequences.decoding import read_image
from jvtrack.sequences.groundtruth import SEPARATORS, read_groundtruth
from jvtrack.sequences.sequence import Sequence, SequenceError

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")
OTB_GROUNDTRUTH = "groundtruth_rect.txt"
VOT_GROUNDTRUTH = "groundtruth.txt"
VOT_IMAGE_DIRS = ("imgs", "images", "color")


def _image_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir()
                  if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def _frame_range(folder: Path) -> tuple[Path, int, int] | None:
    """The 1-based inclusive frame range ``(file, first, last)`` stored in the folder, if any."""
    cfg = folder / "cfg.json"
    if cfg.is_file():
        try:
            data = json.loads(cfg.read_text())
            return cfg, int(data["startFrame"]), int(data["endFrame"])
        except (ValueError, KeyError, TypeError):
            raise SequenceError(
                f"{cfg}: expected a JSON object with integer startFrame and endFrame") from None
    for frames_txt in sorted(folder.glob("*_frames.txt")):
        fields = [f for f in SEPARATORS.split(frames_txt.read_text().strip()) if f]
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
                f"{range_file}: frames {first}..{last} requested but {image_dir} lacks frame "
                f"{missing[0]}"
            )
        return [by_number[k] for k in range(first, last + 1)]
    if last > len(images):
        raise SequenceError(f"{range_file}: frames {first}..{last} requested but {image_dir} "
                            f"has {len(images)} images")
    return images[first - 1 : last]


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
        check_first_box(first_box, read_image(images[0]).shape[:2], images[0])
        return Sequence(folder.name, tuple(map(str, images)), None,
                        _user_boxes(first_box, len(images)))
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
        raise SequenceError(f"{gt_file}: {len(boxes)} ground-truth rows but {len(images)} images "
                            f"in {image_dir}")
    check_first_box(boxes[0], read_image(images[0]).shape[:2], gt_file)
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


def find_sequences(paths, *, names=None) -> list[Sequence]:
    """Annotated sequences under the given paths.

    Args:
      paths: one path or several; each is a sequence folder or a folder of sequence folders
        (its annotated subfolders, sorted by name).
      names: None (all), or the sequence names to keep.
    Returns:
      the :class:`Sequence` of each, in order.
    Raises:
      SequenceError: a path is missing or holds no annotated sequence, a sequence is bad, or a
        name in ``names`` is not among them.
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
        subs = sorted((p for p in path.iterdir() if p.is_dir() and is_sequence_folder(p)),
                      key=lambda p: p.name)
        if not subs:
            raise SequenceError(
                f"{path}: no sequence found ({OTB_GROUNDTRUTH} or {VOT_GROUNDTRUTH} in it or in "
                "its subfolders)"
            )
        found.extend(load_sequence(p) for p in subs)
    if names is None:
        return found
    missing = set(names) - {seq.name for seq in found}
    if missing:
        raise SequenceError(f"no sequence named {', '.join(sorted(missing))}")
    return [seq for seq in found if seq.name in set(names)]
