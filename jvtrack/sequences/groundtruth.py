"""Ground-truth text files: read OTB / UAV123 / VOT rows, write boxes in the OTB format.

Rows are split on ``[,\\t ]+`` (:data:`SEPARATORS`) and hold 4 numbers (``x, y, w, h``) or 8
(a VOT polygon, read as its axis-aligned bounds).
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from jvtrack.sequences.sequence import SequenceError

SEPARATORS = re.compile(r"[,\t ]+")  # between the numbers of a ground-truth row or a box string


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
        fields = [f for f in SEPARATORS.split(line) if f]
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
            raise SequenceError(
                f"{path}:{lineno}: expected 4 or 8 values, got {len(values)}: {line!r}")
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
