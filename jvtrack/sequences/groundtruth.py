"""Ground-truth text files: read OTB / UAV123 / VOT rows, write boxes (OTB, 1-based, by default).

Rows are split on ``[,\\t ]+`` (:data:`SEPARATORS`) and hold 4 numbers (``x, y, w, h``) or 8
(a VOT polygon, read as its axis-aligned bounds). Lines starting with ``#`` are comments; a
comment before the first row that says ``1-based`` or ``0-based`` states the file's convention
(the header :func:`write_boxes` writes, :data:`HEADERS`), and a file that states one is read in
it.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from jvtrack.sequences.sequence import SequenceError

SEPARATORS = re.compile(r"[,\t ]+")  # between the numbers of a ground-truth row or a box string
# The header line of a file from write_boxes, by one_based; STATED finds the convention in it.
HEADERS = {True: "# x,y,w,h px, 1-based (OTB: the top-left pixel is 1,1)",
           False: "# x,y,w,h px, 0-based (the top-left pixel is 0,0)"}
STATED = re.compile(r"\b([01])-based\b")


def read_groundtruth(path, *, one_based: bool) -> np.ndarray:
    """Read a ground-truth text file.

    Args:
      path: file with one row per frame of 4 (``x, y, w, h``) or 8 (polygon) numbers, split on
        ``[,\\t ]+``; blank lines and ``#`` comments are skipped.
      one_based: subtract 1 from x and y (OTB/UAV123 files) in a file that does not state its
        convention; a file that states one in its header (as :func:`write_boxes` writes) is
        read in that one.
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
    rows, stated = [], None
    for lineno, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line:
            continue
        if line.startswith("#"):
            found = STATED.search(line)
            if found and not rows and stated is None:
                stated = found[1] == "1"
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
    if one_based if stated is None else stated:
        boxes[:, :2] -= 1.0
    invalid = ~(np.all(np.isfinite(boxes), axis=1) & (boxes[:, 2] > 0) & (boxes[:, 3] > 0))
    boxes[invalid] = np.nan
    return boxes


def write_boxes(path, boxes, *, one_based: bool = True) -> None:
    """Write boxes as text, ``x,y,w,h`` comma separated, one row a frame, after a header line
    that states the convention (:data:`HEADERS`): by default the OTB format (1-based).

    Each number is written as the shortest decimal that reads back to the same float64, so
    :func:`read_groundtruth` returns the boxes exactly whenever ``x + 1`` is exact in float64
    (always for float32 boxes, as the trackers return; and always when ``one_based=False``).
    NaN rows are written as ``NaN,NaN,NaN,NaN``. The header is a ``#`` comment, which
    ``numpy.loadtxt`` skips by default.

    Args:
      path: output file (parent folders are created).
      boxes: (T, 4) float ``[x, y, w, h]``, 0-based px.
      one_based: write x and y 1-based (OTB) or as they are (0-based).
    """
    boxes = np.asarray(boxes, np.float64)
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise ValueError(f"boxes must be (T, 4); got shape {boxes.shape}")
    out = boxes.copy()
    if one_based:
        out[:, :2] += 1.0
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = lambda v: "NaN" if np.isnan(v) else np.format_float_positional(v, trim="-")
    path.write_text(HEADERS[one_based] + "\n"
                    + "".join(",".join(fmt(v) for v in row) + "\n" for row in out))
