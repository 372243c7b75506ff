"""Sequence layouts: find a sequence's frames and ground truth in a folder or a video file.

Layouts recognized by :func:`load_sequence` (whole benchmarks, their roots, several targets in
one folder and attributes: :mod:`jvtrack.sequences.datasets`):

- OTB / UAV123: ``groundtruth_rect.txt`` beside ``img/`` (images sorted by name). The file is
  1-based: 1 is subtracted from x and y. The attributes come from ``cfg.json``'s
  ``attributes`` or an ``attrs.txt`` (``SV, DEF, ...``) when the folder has one.
- LaSOT: ``groundtruth.txt`` beside ``img/`` and ``full_occlusion.txt`` / ``out_of_view.txt``
  (one line of comma-separated 0/1 per frame, kept as ``frame_tags``). Read as 1-based, as
  OTB: LaSOT's annotations and its toolkit follow OTB's MATLAB conventions.
- VOT: ``groundtruth.txt`` beside ``imgs/``, ``images/`` or ``color/`` (or the images in the
  folder itself, as in the official VOT2013-2016 packages). VOT coordinates are taken as
  0-based and nothing is subtracted: the VOT toolkit (C region code behind trax) rasterizes
  regions onto pixel indices starting at (0, 0) (the check behind this reading: decision record
  "VOT ground truth is 0-based"). 8-value rows (polygons) become their axis-aligned bounds,
  4-value rows are ``x, y, w, h``. Per-frame tag files (VOT's ``occlusion.tag`` and the like,
  GOT-10k's ``absence.label``, ``cut_by_image.label``, ``cover.label``: one number per line)
  become ``frame_tags``.
- GOT-10k: a VOT-style folder (images in it, ``groundtruth.txt``, 0-based as the toolkit reads
  it) with ``meta_info.ini``, whose ``object_class`` becomes the tag ``class:<name>``. A test
  sequence (``GOT-10k_Test_*``) publishes only its first box: the later rows are NaN.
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

import configparser
import json
import re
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
LASOT_TAG_FILES = ("full_occlusion.txt", "out_of_view.txt")
TAG_SUFFIXES = (".tag", ".label")  # VOT's and GOT-10k's per-frame tag files
GOT10K_TEST = re.compile(r"GOT-10k_Test_\d+")
# OTB-100's sequences whose ground truth covers part of the images, as the benchmark's own
# sequence list gives them (1-based, inclusive), used when the folder has no cfg.json
OTB_FRAME_RANGES = {"David": (300, 770), "Diving": (1, 215), "Football1": (1, 74),
                    "Freeman3": (1, 460), "Freeman4": (1, 283)}


def _image_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir()
                  if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def stored_frame_range(folder: Path) -> tuple[Path, int, int] | None:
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


def _is_lasot(folder: Path) -> bool:
    return (folder / VOT_GROUNDTRUTH).is_file() and (folder / "img").is_dir() and any(
        (folder / name).is_file() for name in LASOT_TAG_FILES)


def _tag_values(path: Path, num_frames: int) -> np.ndarray:
    """(T,) float64 per-frame values of a tag file (one number per line, or one line of comma-
    separated numbers); a shorter file (VOT writes tag files up to the last tagged frame) is
    padded with 0."""
    fields = [f for f in re.split(r"[,\s]+", path.read_text().strip()) if f]
    try:
        values = np.asarray([float(f) for f in fields], np.float64)
    except ValueError:
        raise SequenceError(f"{path}: expected one number per frame") from None
    if len(values) > num_frames:
        raise SequenceError(f"{path}: {len(values)} values for {num_frames} frames")
    return np.pad(values, (0, num_frames - len(values)))


def _frame_tags(folder: Path, num_frames: int) -> dict[str, np.ndarray] | None:
    files = [folder / name for name in LASOT_TAG_FILES if (folder / name).is_file()]
    files += sorted(p for p in folder.iterdir() if p.is_file() and p.suffix in TAG_SUFFIXES)
    if not files:
        return None
    return {p.name.split(".")[0]: _tag_values(p, num_frames) for p in files}


def otb_tags(folder: Path) -> tuple[str, ...]:
    """OTB attributes from ``cfg.json`` (``attributes``) or ``attrs.txt`` (``SV, DEF, ...``)."""
    cfg, attrs = folder / "cfg.json", folder / "attrs.txt"
    if cfg.is_file():
        listed = json.loads(cfg.read_text()).get("attributes", [])
        if listed:
            return tuple(str(a) for a in listed)
    if attrs.is_file():
        return tuple(a for a in SEPARATORS.split(attrs.read_text().strip()) if a)
    return ()


def _got10k_tags(folder: Path) -> tuple[str, ...]:
    meta = folder / "meta_info.ini"
    if not meta.is_file():
        return ()
    parser = configparser.ConfigParser()
    try:
        parser.read_string(meta.read_text())
    except configparser.Error as err:
        raise SequenceError(f"{meta}: not an ini file ({err})") from None
    for section in parser.sections():
        if parser.has_option(section, "object_class"):
            return (f"class:{parser.get(section, 'object_class').strip()}",)
    return ()


def annotated_sequence(name: str, gt_file: Path, image_dir: Path, *, one_based: bool,
                       frame_range=None, first_box_only: bool = False, tags=(),
                       tag_folder: Path | None = None) -> Sequence:
    """A sequence from its ground-truth file and image folder (the layouts' common part).

    Args:
      name: the sequence's name.
      gt_file: its ground truth (:func:`read_groundtruth`).
      image_dir: its images, sorted by name.
      one_based: the file's convention (OTB, UAV123, LaSOT: True; VOT, GOT-10k: False).
      frame_range: ``(file, first, last)``, 1-based inclusive, or None (every image).
      first_box_only: the file holds the first box only (GOT-10k's test split): the later
        rows are NaN.
      tags: the sequence's attributes.
      tag_folder: where its per-frame tag files are (None: none are read).
    Raises:
      SequenceError: no images, rows and images that do not match, a bad first box.
    """
    if not image_dir.is_dir():
        raise SequenceError(f"{image_dir}: image folder not found (needed beside {gt_file})")
    images = _image_files(image_dir)
    if not images:
        raise SequenceError(f"{image_dir}: no images ({', '.join(IMAGE_SUFFIXES)})")
    boxes = read_groundtruth(gt_file, one_based=one_based)
    if frame_range is None and len(images) != len(boxes) and gt_file.parent.name in (
            OTB_FRAME_RANGES) and gt_file.name == OTB_GROUNDTRUTH:
        frame_range = (gt_file, *OTB_FRAME_RANGES[gt_file.parent.name])
    if frame_range is not None:
        images = _select_frames(images, image_dir, frame_range)
    if first_box_only:
        boxes = np.concatenate([boxes[:1], np.full((len(images) - 1, 4), np.nan)])
    if len(images) != len(boxes):
        how = (f"{frame_range[0].name} gives {len(images)} frames "
               f"({frame_range[1]}..{frame_range[2]})" if frame_range is not None
               else f"{len(images)} images in {image_dir}")
        raise SequenceError(f"{gt_file}: {len(boxes)} ground-truth rows but {how}")
    check_first_box(boxes[0], read_image(images[0]).shape[:2], gt_file)
    frame_tags = None if tag_folder is None else _frame_tags(tag_folder, len(images))
    return Sequence(name, tuple(map(str, images)), None, boxes, tags=tuple(tags),
                    frame_tags=frame_tags)


def _load_folder(folder: Path, box) -> Sequence:
    if box is not None:  # plain images, or an annotated folder tracked from a user box
        image_dir = _image_dir(folder)
        if not image_dir.is_dir():
            raise SequenceError(f"{image_dir}: image folder not found")
        images = _image_files(image_dir)
        if not images:
            raise SequenceError(f"{image_dir}: no images ({', '.join(IMAGE_SUFFIXES)})")
        first_box = parse_box(box)
        check_first_box(first_box, read_image(images[0]).shape[:2], images[0])
        return Sequence(folder.name, tuple(map(str, images)), None,
                        _user_boxes(first_box, len(images)))
    otb, vot = folder / OTB_GROUNDTRUTH, folder / VOT_GROUNDTRUTH
    if otb.is_file():
        return annotated_sequence(folder.name, otb, folder / "img", one_based=True,
                                  frame_range=stored_frame_range(folder), tags=otb_tags(folder))
    if _is_lasot(folder):
        return annotated_sequence(folder.name, vot, folder / "img", one_based=True,
                                  tags=(f"class:{folder.parent.name}",), tag_folder=folder)
    if vot.is_file():
        return annotated_sequence(folder.name, vot, _image_dir(folder), one_based=False,
                                  frame_range=stored_frame_range(folder),
                                  first_box_only=bool(GOT10K_TEST.fullmatch(folder.name)),
                                  tags=_got10k_tags(folder), tag_folder=folder)
    numbered = otb_target_files(folder)
    if numbered:
        raise SequenceError(
            f"{folder}: {len(numbered)} targets ({', '.join(p.name for p in numbered)}): "
            "find_sequences loads each as its own sequence")
    raise SequenceError(
        f"{folder}: no ground truth ({OTB_GROUNDTRUTH} or {VOT_GROUNDTRUTH}); "
        "a plain folder of images needs a first box (box=[x, y, w, h])"
    )


def otb_target_files(folder: Path) -> list[Path]:
    """OTB's ground truth of several targets in one folder (Jogging's ``groundtruth_rect.1.txt``
    and ``groundtruth_rect.2.txt``), empty files left out, sorted by target number."""
    found = [p for p in folder.glob("groundtruth_rect.*.txt")
             if p.name.split(".")[1].isdigit() and p.stat().st_size > 0]
    return sorted(found, key=lambda p: int(p.name.split(".")[1]))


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
