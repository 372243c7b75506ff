"""traj.csv rows and stream messages (jvtrack.stereo.messages)."""
import json
import math

import pytest

from jvtrack.stereo import messages, reasons


def _row(frame, ok, value, **extra):
    row = {"frame": frame, "ok": ok, "reason": "ok" if ok else "missing"}
    row.update({c: (value if ok else math.nan) for c in messages.COLUMNS[3:]})
    row.update(extra)
    return row


def test_round_trip_with_time_and_smoothing(tmp_path):
    path = tmp_path / "traj.csv"
    rows = [
        _row(0, True, 1.5, t=0.0, smooth_x=9.0, smooth_y=8.0, smooth_z=7.0),
        _row(1, False, 0.0, t=0.25, smooth_x=math.nan, smooth_y=math.nan, smooth_z=math.nan),
    ]
    messages.write_trajectory(path, rows)
    header = path.read_text().splitlines()[0].split(",")
    assert tuple(header[:18]) == messages.COLUMNS
    assert header[18:] == ["t", "smooth_x", "smooth_y", "smooth_z"]
    got = messages.read_trajectory(path)
    assert got[0]["tip"] == [9.0, 8.0, 7.0]  # the smoothed tip is what is streamed
    assert got[0]["leds"]["green"] == [1.5, 1.5, 1.5]
    assert got[1] == {
        "frame": 1, "t": 0.25, "ok": False, "reason": "missing", "tip": None,
        "direction": None, "leds": {"red": None, "green": None, "blue": None},
    }
    json.dumps(got)  # plain JSON types


def test_time_defaults_to_frame_rate(tmp_path):
    path = tmp_path / "traj.csv"
    messages.write_trajectory(path, [_row(0, True, 1.0), _row(3, True, 2.0)])
    got = messages.read_trajectory(path)
    assert got[1]["t"] == pytest.approx(3 / messages.DEFAULT_RATE_HZ)
    assert got[1]["tip"] == [2.0, 2.0, 2.0]


def test_pose_message_rules():
    m = messages.pose_message(4, 0.1, True, reasons.OK, (1, 2, 3), (0, 0, 1), None)
    assert m["reason"] == "ok" and m["leds"] == {"red": None, "green": None, "blue": None}
    m = messages.pose_message(4, 0.1, False, 1, (1, 2, 3), (0, 0, 1), {"red": (1, 1, 1)})
    assert m["tip"] is None and m["leds"]["red"] is None and m["reason"] == "missing"
    with pytest.raises(ValueError, match="finite"):
        messages.pose_message(0, 0.0, True, "ok", (math.nan, 0, 0), (0, 0, 1), None)


def test_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        messages.read_trajectory(tmp_path / "absent.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,ok\n0,1\n")
    with pytest.raises(ValueError, match="not a traj.csv"):
        messages.read_trajectory(bad)
    path = tmp_path / "t.csv"
    messages.write_trajectory(path, [_row(0, True, 1.0)])
    path.write_text(path.read_text().replace("1.0", "abc", 1))
    with pytest.raises(ValueError, match="not a number"):
        messages.read_trajectory(path)
