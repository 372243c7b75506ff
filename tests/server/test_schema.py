"""The pose stream's schema (jvtrack.server.schema): traj.csv rows, pose messages from tracked
pairs, the server's message texts and the client message checks."""
import json
import math

import numpy as np
import pytest

from jvtrack.server import schema
from jvtrack.stereo import reasons, track

# the contract, written out: traj.csv's header and a pose message's keys
HEADER = ("frame,ok,reason,tip_x,tip_y,tip_z,dir_x,dir_y,dir_z,red_x,red_y,red_z,green_x,"
          "green_y,green_z,blue_x,blue_y,blue_z")


def _row(frame, ok, value, **extra):
    row = {"frame": frame, "ok": ok, "reason": "ok" if ok else "missing"}
    row.update({c: (value if ok else math.nan) for c in schema.COLUMNS[3:]})
    row.update(extra)
    return row


def _pair(frame, ok, *, smoothed=None):
    leds = np.array([[35.0, 0.0, 110.0], [-17.0, 30.0, 110.0], [-17.0, -30.0, 110.0]],
                    np.float32) + frame
    nan3 = np.full(3, np.nan, np.float32)
    return track.TrackedPair(
        frame, frame / 30.0, ok, reasons.OK if ok else reasons.MISSING,
        np.array([1.0, 2.0, 3.0], np.float32) if ok else nan3,
        np.array([0.0, 0.6, -0.8], np.float32) if ok else nan3,
        leds if ok else np.full((3, 3), np.nan, np.float32), smoothed)


def test_columns_are_the_contract():
    assert ",".join(schema.COLUMNS) == HEADER
    assert schema.TIME_COLUMN == "t" and schema.SMOOTH_COLUMNS == ("smooth_x", "smooth_y",
                                                                    "smooth_z")


def test_round_trip_with_time_and_smoothing(tmp_path):
    path = tmp_path / "traj.csv"
    rows = [
        _row(0, True, 1.5, t=0.0, smooth_x=9.0, smooth_y=8.0, smooth_z=7.0),
        _row(1, False, 0.0, t=0.25, smooth_x=math.nan, smooth_y=math.nan, smooth_z=math.nan),
    ]
    schema.write_trajectory(path, rows)
    lines = path.read_text().splitlines()
    assert lines[0] == HEADER + ",t,smooth_x,smooth_y,smooth_z"
    assert lines[2] == "1,0,missing" + "," * 15 + ",0.25,,,"  # not ok: coordinates empty
    got = schema.read_trajectory(path)
    assert got[0]["tip"] == [9.0, 8.0, 7.0]  # the smoothed tip is what is streamed
    assert got[0]["leds"]["green"] == [1.5, 1.5, 1.5]
    assert got[1] == {
        "frame": 1, "t": 0.25, "ok": False, "reason": "missing", "tip": None,
        "direction": None, "leds": {"red": None, "green": None, "blue": None},
    }
    json.dumps(got)  # plain JSON types


def test_time_defaults_to_frame_rate(tmp_path):
    path = tmp_path / "traj.csv"
    schema.write_trajectory(path, [_row(0, True, 1.0), _row(3, True, 2.0)])
    got = schema.read_trajectory(path)
    assert got[1]["t"] == pytest.approx(3 / schema.DEFAULT_RATE_HZ)
    assert got[1]["tip"] == [2.0, 2.0, 2.0]


def test_pose_message_rules():
    m = schema.pose_message(4, 0.1, True, reasons.OK, (1, 2, 3), (0, 0, 1), None)
    assert list(m) == list(schema.POSE_FIELDS)
    assert m["reason"] == "ok" and m["leds"] == {"red": None, "green": None, "blue": None}
    m = schema.pose_message(4, 0.1, False, 1, (1, 2, 3), (0, 0, 1), {"red": (1, 1, 1)})
    assert m["tip"] is None and m["leds"]["red"] is None and m["reason"] == "missing"
    with pytest.raises(ValueError, match="finite"):
        schema.pose_message(0, 0.0, True, "ok", (math.nan, 0, 0), (0, 0, 1), None)


def test_a_tracked_pair_as_row_and_message(tmp_path):
    smoothed = np.array([1.5, 2.5, 3.5], np.float32)
    pairs = [_pair(0, True, smoothed=smoothed), _pair(1, False, smoothed=smoothed)]
    rows = [schema.pair_row(p) for p in pairs]
    assert rows[0]["red_x"] == 35.0 and rows[0]["blue_y"] == -30.0 and rows[0]["t"] == 0.0
    assert rows[1]["reason"] == "missing" and math.isnan(rows[1]["tip_x"])
    path = tmp_path / "traj.csv"
    schema.write_trajectory(path, rows)
    # what the replay streams from the file is what the tracker streamed live
    assert schema.read_trajectory(path) == [schema.pair_message(p) for p in pairs]
    msg = schema.pair_message(pairs[0])
    assert msg["tip"] == [1.5, 2.5, 3.5]  # the smoothed tip, not the measured one
    assert msg["leds"]["green"] == [-17.0, 30.0, 110.0]
    no_smoothing = _pair(2, True)
    assert "smooth_x" not in schema.pair_row(no_smoothing)
    assert schema.pair_message(no_smoothing)["tip"] == [1.0, 2.0, 3.0]


def test_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        schema.read_trajectory(tmp_path / "absent.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,ok\n0,1\n")
    with pytest.raises(ValueError, match="not a traj.csv"):
        schema.read_trajectory(bad)
    path = tmp_path / "t.csv"
    schema.write_trajectory(path, [_row(0, True, 1.0)])
    path.write_text(path.read_text().replace("1.0", "abc", 1))
    with pytest.raises(ValueError, match="not a number"):
        schema.read_trajectory(path)


def test_server_message_texts():
    pose = schema.pose_message(2, 0.5, True, "ok", (1, 2, 3), (0, 0, 1), None)
    assert json.loads(schema.encode_pose(pose)) == {**pose, "type": "pose"}
    for bad, match in ((["frame"], "must be a dict"), ({"frame": 1}, "without t"),
                       ({**pose, "t": math.nan}, "not JSON"), ({**pose, "tip": {1}}, "not JSON")):
        with pytest.raises(ValueError, match=match):
            schema.encode_pose(bad)
    assert json.loads(schema.encode_hello({"unit": "mm"})) == {
        "type": "hello", "server": "jvtrack", "scene": {"unit": "mm"}}
    assert json.loads(schema.encode_pong(7, 12.5)) == {"type": "pong", "id": 7,
                                                       "server_time": 12.5}
    assert json.loads(schema.encode_error("bad_field", "why")) == {
        "type": "error", "error": "bad_field", "detail": "why"}


def test_valid_client_messages_pass():
    assert schema.parse_client_message('{"type": "ping"}') == {"type": "ping"}
    assert schema.parse_client_message('{"type": "ping", "id": 3}')["id"] == 3
    msg = schema.parse_client_message('{"type": "hello", "token": "t", "client": "quest"}')
    assert msg == {"type": "hello", "token": "t", "client": "quest"}


@pytest.mark.parametrize("raw, code", [
    ('{"type": "hello", "token": 5}', "bad_field"),
    ('{"type": "ping", "id": 1.5}', "bad_field"),
    ('{"type": "ping", "id": null}', "bad_field"),
    ('{"type": 3}', "unknown_type"),
    ('"ping"', "not_object"),
    ("", "not_json"),
    ("\u00e9" * (schema.MAX_MESSAGE_BYTES // 2 + 1), "too_large"),  # counted in UTF-8 bytes
    (b'{"type": "ping"}', "binary"),
])
def test_invalid_client_messages_name_the_problem(raw, code):
    with pytest.raises(schema.ClientMessageError) as e:
        schema.parse_client_message(raw)
    assert e.value.code == code


def test_query_token():
    assert schema.query_token("/ws?token=a%2Fb&x=1") == "a/b"
    assert schema.query_token("/ws") is None
