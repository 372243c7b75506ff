"""The pose record: one tracked stereo pair as a traj.csv row and as a stream message.

traj.csv (a contract) has a header and one row per pair, columns ``COLUMNS``: ``frame, ok,
reason, tip_x, tip_y, tip_z, dir_x, dir_y, dir_z, red_x, ..., blue_z`` (``ok`` 1 or 0, ``reason``
a name of ``jvtrack.stereo.reasons``, coordinates empty when not ok), then optionally ``t``
(seconds since the first pair) and ``smooth_x, smooth_y, smooth_z`` (the smoothed tip, when
smoothing was on). Coordinates are in the table frame (with a registration) or the left camera's
frame, in the calibration's length unit (mm in the simulation).

A stream message is a JSON-ready dict ``{"frame", "t", "ok", "reason", "tip": [x, y, z],
"direction": [x, y, z], "leds": {"red": [..], "green": [..], "blue": [..]}}`` with plain
floats, and None for every vector when the pair was not tracked. ``tip`` is the smoothed tip
when the row has one, the per-frame measurement otherwise.
"""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

COLORS = ("red", "green", "blue")
COLUMNS = (
    ("frame", "ok", "reason")
    + tuple(f"tip_{a}" for a in "xyz")
    + tuple(f"dir_{a}" for a in "xyz")
    + tuple(f"{c}_{a}" for c in COLORS for a in "xyz")
)
TIME_COLUMN = "t"
SMOOTH_COLUMNS = ("smooth_x", "smooth_y", "smooth_z")
DEFAULT_RATE_HZ = 30.0  # replay rate of a traj.csv without a t column


def _vector(v):
    """A 3-vector as a list of floats, or None when absent or not finite."""
    if v is None:
        return None
    out = [float(x) for x in v]
    if len(out) != 3:
        raise ValueError(f"expected a 3-vector, got {len(out)} values")
    return out if all(math.isfinite(x) for x in out) else None


def pose_message(frame, t, ok, reason, tip, direction, leds) -> dict:
    """One pose as a JSON-ready dict.

    frame: int pair index; t: float seconds since the first pair; ok: bool; reason: str name
    (or int code) of the outcome; tip, direction: 3-vectors (any sequence of numbers) or None;
    leds: {"red", "green", "blue"} -> 3-vector or None (or None for all). When not ok, tip,
    direction and every LED are None.
    """
    from jvtrack.stereo import reasons

    ok = bool(ok)
    leds = leds or {}
    msg = {
        "frame": int(frame),
        "t": float(t),
        "ok": ok,
        "reason": reason if isinstance(reason, str) else reasons.name(reason),
        "tip": _vector(tip) if ok else None,
        "direction": _vector(direction) if ok else None,
        "leds": {c: (_vector(leds.get(c)) if ok else None) for c in COLORS},
    }
    if ok and (msg["tip"] is None or msg["direction"] is None):
        raise ValueError(f"frame {frame}: ok pose without a finite tip and direction")
    return msg


def _cell(v) -> str:
    return "" if v is None or not math.isfinite(float(v)) else repr(float(v))


def write_trajectory(path, rows) -> None:
    """Write traj.csv from an iterable of row dicts keyed by ``COLUMNS`` (plus optional ``t``
    and ``smooth_*``; the header holds the optional columns present in the first row).
    Coordinates are floats (NaN written empty), ``ok`` bool, ``reason`` a name."""
    rows = iter(rows)
    first = next(rows, None)
    extra = () if first is None else tuple(
        c for c in (TIME_COLUMN,) + SMOOTH_COLUMNS if c in first
    )
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS + extra)
        for row in itertools.chain([first] if first is not None else [], rows):
            w.writerow(_format(row, extra))


def _format(row, extra):
    out = [str(int(row["frame"])), "1" if row["ok"] else "0", str(row["reason"])]
    out += [_cell(row[c]) for c in COLUMNS[3:]]
    out += [_cell(row[c]) for c in extra]
    return out


def _float(text, path, line, column):
    if text.strip() == "":
        return float("nan")
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{path}:{line}: column {column!r}: not a number: {text!r}") from None


def read_trajectory(path) -> list[dict]:
    """Parse a traj.csv into stream messages (``pose_message`` dicts), in file order.

    ``t`` comes from the t column, or ``frame / DEFAULT_RATE_HZ`` without one; ``tip`` is the
    smoothed tip when the file has smooth_* columns. Raises FileNotFoundError for a missing
    file and ValueError naming the file and line for a header without the contract's columns
    or a malformed row.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"trajectory file not found: {path}")
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            raise ValueError(f"{path}: empty file, expected a traj.csv header")
        header = [h.strip() for h in header]
        missing = [c for c in COLUMNS if c not in header]
        if missing:
            raise ValueError(f"{path}: not a traj.csv: missing columns {', '.join(missing)}")
        index = {c: i for i, c in enumerate(header)}
        smooth = all(c in index for c in SMOOTH_COLUMNS)
        messages = []
        for line, cells in enumerate(reader, start=2):
            if not cells:
                continue
            if len(cells) != len(header):
                raise ValueError(
                    f"{path}:{line}: expected {len(header)} cells, got {len(cells)}"
                )

            def vec(names, _cells=cells, _line=line):
                return [_float(_cells[index[n]], path, _line, n) for n in names]

            try:
                frame = int(cells[index["frame"]])
            except ValueError:
                raise ValueError(f"{path}:{line}: frame is not an integer") from None
            ok_text = cells[index["ok"]].strip()
            if ok_text not in ("0", "1"):
                raise ValueError(f"{path}:{line}: ok must be 0 or 1, got {ok_text!r}")
            t = (
                _float(cells[index[TIME_COLUMN]], path, line, TIME_COLUMN)
                if TIME_COLUMN in index
                else frame / DEFAULT_RATE_HZ
            )
            tip = vec(SMOOTH_COLUMNS if smooth else ("tip_x", "tip_y", "tip_z"))
            ok = ok_text == "1" and all(math.isfinite(x) for x in tip)
            messages.append(
                pose_message(
                    frame, t, ok, cells[index["reason"]].strip(), tip,
                    vec(("dir_x", "dir_y", "dir_z")),
                    {c: vec((f"{c}_x", f"{c}_y", f"{c}_z")) for c in COLORS},
                )
            )
    return messages
