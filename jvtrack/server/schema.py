"""The pose stream's schema: the traj.csv record, the messages the server sends, and the
client messages it accepts. Every field name here is a contract (``jvtrack stereo track`` and
``stereo demo`` write traj.csv, ``stereo serve --replay`` reads it, static/viewer.js reads the
messages).

traj.csv has a header and one row per pair, columns ``COLUMNS``: ``frame, ok, reason, tip_x,
tip_y, tip_z, dir_x, dir_y, dir_z, red_x, ..., blue_z`` (``ok`` 1 or 0, ``reason`` a name of
``jvtrack.stereo.reasons``, coordinates empty when not ok), then optionally ``t`` (seconds since
the first pair), ``smooth_x, smooth_y, smooth_z`` (the smoothed tip, when smoothing was on)
and ``capture_time`` (``jvtrack.stereo.sources``: the Unix time, s, at which two cameras
grabbed the pair; empty for recorded input, whose capture time is not known).
Coordinates are in the table frame (with a registration) or the left camera's frame, in the
calibration's length unit (mm in the simulation).

Server -> client, one JSON object per WebSocket text message, with a ``type``:

- ``"pose"``: ``{"type", "frame", "t", "ok", "reason", "tip": [x, y, z], "direction": [x, y,
  z], "leds": {"red": [..], "green": [..], "blue": [..]}}`` with plain floats, and null for
  every vector when the pair was not tracked (``pose_message``). ``tip`` is the smoothed tip
  when the pair has one, the per-pair measurement otherwise.
- ``"hello"``: ``{"type", "server": "jvtrack", "scene"}``, sent once a client is admitted and
  as the answer to its hello (the scene: ``jvtrack.server.scene``).
- ``"pong"``: ``{"type", "id", "server_time"}`` (seconds since the epoch), the answer to a ping.
- ``"error"``: ``{"type", "error": <code>, "detail": <text>}``.

Client -> server, nothing but:

- ``{"type": "hello", "token": str, "client": str}`` (both optional): presents the token when it
  was not in the URL (``/ws?token=...``); answered by a hello.
- ``{"type": "ping", "id": int | str}`` (id optional): answered by a pong, so a viewer can
  measure its round trip.

A message longer than ``MAX_MESSAGE_BYTES``, not JSON, not an object, of another type or with
other fields gets an error message and the connection stays open; frames over
``FRAME_LIMIT_BYTES`` are refused by the WebSocket library itself, which closes that connection
with code 1009 before reading them into memory.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from jvtrack.stereo import reasons

COLORS = ("red", "green", "blue")
COLUMNS = (
    ("frame", "ok", "reason")
    + tuple(f"tip_{a}" for a in "xyz")
    + tuple(f"dir_{a}" for a in "xyz")
    + tuple(f"{c}_{a}" for c in COLORS for a in "xyz")
)
TIME_COLUMN = "t"
SMOOTH_COLUMNS = ("smooth_x", "smooth_y", "smooth_z")
CAPTURE_COLUMN = "capture_time"  # Unix time the cameras grabbed the pair, s; empty: unknown
DEFAULT_RATE_HZ = 30.0  # replay rate of a traj.csv without a t column
POSE_FIELDS = ("frame", "t", "ok", "reason", "tip", "direction", "leds")

MAX_MESSAGE_BYTES = 4096  # the longest client message answered (UTF-8 bytes)
FRAME_LIMIT_BYTES = 65536  # the longest frame read at all (the library closes with 1009)
MAX_STRING = 256  # the longest string field
CLIENT_MESSAGES = {  # type -> {field: allowed python types}; every field is optional
    "hello": {"token": (str,), "client": (str,)},
    "ping": {"id": (int, str)},
}


# ---- poses: traj.csv rows and pose messages ----

def _vector(v):
    """A 3-vector as a list of floats, or None when absent or not finite."""
    if v is None:
        return None
    out = [float(x) for x in v]
    if len(out) != 3:
        raise ValueError(f"expected a 3-vector, got {len(out)} values")
    return out if all(math.isfinite(x) for x in out) else None


def pose_message(frame, t, ok, reason, tip, direction, leds) -> dict:
    """One pose as a JSON-ready dict (the pose message without its ``type``).

    frame: int pair index; t: float seconds since the first pair; ok: bool; reason: str name
    (or int code) of the outcome; tip, direction: 3-vectors (any sequence of numbers) or None;
    leds: {"red", "green", "blue"} -> 3-vector or None (or None for all). When not ok, tip,
    direction and every LED are None. Raises ValueError for an ok pose without a finite tip
    and direction.
    """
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


def pair_message(pair) -> dict:
    """The pose message of one tracked pair (``jvtrack.stereo.track.TrackedPair``): its tip
    is the smoothed one when the pair has one."""
    tip = pair.tip if pair.smoothed is None else pair.smoothed
    leds = {c: pair.leds[k] for k, c in enumerate(COLORS)}
    return pose_message(pair.frame, pair.t, pair.ok, pair.reason, tip, pair.direction, leds)


def pair_row(pair) -> dict:
    """The traj.csv row (``write_trajectory``) of one tracked pair
    (``jvtrack.stereo.track.TrackedPair``: leds (3, 3) red, green, blue; smoothed (3,) or None,
    which leaves out the smooth_* columns; capture_time, NaN when unknown). Keys: ``COLUMNS``,
    ``t``, ``SMOOTH_COLUMNS`` and ``CAPTURE_COLUMN``."""
    row = {"frame": int(pair.frame), "ok": bool(pair.ok), "reason": reasons.name(pair.reason),
           TIME_COLUMN: float(pair.t)}
    for name, vec in (("tip", pair.tip), ("dir", pair.direction)):
        row.update({f"{name}_{a}": float(v) for a, v in zip("xyz", vec)})
    for k, color in enumerate(COLORS):
        row.update({f"{color}_{a}": float(v) for a, v in zip("xyz", pair.leds[k])})
    if pair.smoothed is not None:
        row.update({c: float(v) for c, v in zip(SMOOTH_COLUMNS, pair.smoothed)})
    row[CAPTURE_COLUMN] = float(pair.capture_time)
    return row


def _cell(v) -> str:
    return "" if v is None or not math.isfinite(float(v)) else repr(float(v))


def write_trajectory(path, rows) -> None:
    """Write traj.csv from an iterable of row dicts keyed by ``COLUMNS`` (plus optional ``t``,
    ``smooth_*`` and ``capture_time``; the header holds the optional columns present in the
    first row, in that order).
    Coordinates are floats (NaN written empty), ``ok`` bool, ``reason`` a name."""
    rows = iter(rows)
    first = next(rows, None)
    extra = () if first is None else tuple(
        c for c in (TIME_COLUMN,) + SMOOTH_COLUMNS + (CAPTURE_COLUMN,) if c in first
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
    """Parse a traj.csv into pose messages (``pose_message`` dicts), in file order.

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


# ---- server -> client: the JSON text of each message ----

def encode_pose(message: dict) -> str:
    """The pose message's text: ``message`` (a ``pose_message`` dict, at least
    ``POSE_FIELDS``, finite numbers and None for missing values) with ``"type": "pose"``.
    Raises ValueError for a message that is not such a dict or not JSON-serializable."""
    if not isinstance(message, dict):
        raise ValueError(f"a pose message must be a dict, got {type(message).__name__}")
    missing = [k for k in POSE_FIELDS if k not in message]
    if missing:
        raise ValueError(f"pose message without {', '.join(missing)}")
    try:
        return json.dumps({**message, "type": "pose"}, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise ValueError(f"pose message is not JSON-serializable: {e}") from None


def encode_hello(scene: dict) -> str:
    """The hello message's text; scene: a checked scene (``jvtrack.server.scene``)."""
    return json.dumps({"type": "hello", "server": "jvtrack", "scene": scene})


def encode_pong(ping_id, server_time: float) -> str:
    """The answer to a ping: its id (None without one) and the server's clock, seconds."""
    return json.dumps({"type": "pong", "id": ping_id, "server_time": server_time})


def encode_error(code: str, detail: str) -> str:
    """The text of an error message to a client: a short code and a sentence."""
    return json.dumps({"type": "error", "error": code, "detail": detail})


# ---- client -> server ----

class ClientMessageError(ValueError):
    """A client message the server refuses: ``code`` (a short name) and the message (detail)."""

    def __init__(self, code: str, detail: str):
        super().__init__(detail)
        self.code = code


def parse_client_message(raw: str | bytes) -> dict:
    """Validate one client message against ``CLIENT_MESSAGES``; returns the decoded dict.

    raw: the WebSocket message (str for a text frame, bytes for a binary one). Raises
    ClientMessageError (code "binary", "too_large", "not_json", "not_object", "unknown_type" or
    "bad_field").
    """
    if isinstance(raw, (bytes, bytearray, memoryview)):
        raise ClientMessageError("binary", "binary messages are not accepted; send JSON text")
    size = len(raw.encode("utf-8", "surrogatepass"))
    if size > MAX_MESSAGE_BYTES:
        raise ClientMessageError(
            "too_large", f"message of {size} bytes, the limit is {MAX_MESSAGE_BYTES}"
        )
    try:
        msg = json.loads(raw)
    except ValueError as e:
        raise ClientMessageError("not_json", f"not JSON: {e}") from None
    if not isinstance(msg, dict):
        raise ClientMessageError("not_object", "a message must be a JSON object")
    kind = msg.get("type")
    if not isinstance(kind, str) or kind not in CLIENT_MESSAGES:
        raise ClientMessageError(
            "unknown_type",
            f"'type' must be one of {', '.join(sorted(CLIENT_MESSAGES))}, got {kind!r}",
        )
    fields = CLIENT_MESSAGES[kind]
    for key, value in msg.items():
        if key == "type":
            continue
        if key not in fields:
            raise ClientMessageError("bad_field", f"{kind}: unexpected field {key!r}")
        # bool is an int subclass in Python; JSON true/false is never a valid id
        if isinstance(value, bool) or not isinstance(value, fields[key]):
            raise ClientMessageError("bad_field", f"{kind}: field {key!r} has the wrong type")
        if isinstance(value, str) and len(value) > MAX_STRING:
            raise ClientMessageError(
                "bad_field", f"{kind}: field {key!r} is longer than {MAX_STRING} characters"
            )
    return msg


def query_token(path: str) -> str | None:
    """The ``token`` query parameter of a request path (``/ws?token=...``), or None."""
    values = parse_qs(urlsplit(path).query).get("token")
    return values[0] if values else None
