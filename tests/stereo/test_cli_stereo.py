"""``jvtrack stereo demo | register | track | serve`` (jvtrack.cli.stereo_commands and
stereo_demo): the file contracts and one-line errors. Here, not in tests/cli, for the stereo
session fixtures (tests/stereo/conftest.py)."""
import csv
import json
import shlex
import socket
import time

import cv2
import numpy as np
import pytest

from jvtrack.cli import main
from jvtrack.server import schema
from jvtrack.stereo import rig, simulate


def _write(folder, frames):
    folder.mkdir(parents=True, exist_ok=True)
    for i, f in enumerate(frames):
        cv2.imwrite(str(folder / f"{i:04d}.png"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    return folder


@pytest.fixture(scope="module")
def files(tmp_path_factory, scene, renderer):
    root = tmp_path_factory.mktemp("stereo_cli")
    calib = root / "stereo.json"
    calib.write_text(json.dumps(rig.rig_to_dict(scene.rig)))
    reg_l, reg_r = renderer.registration_pair()
    _write(root / "reg", [reg_l, reg_r])
    rot, tips, _ = simulate.tracing_path(n=240)
    truth = simulate.truth(scene, rot[:6], tips[:6])
    lefts, rights = renderer.sequence(rot[:6], tips[:6])
    _write(root / "L", lefts)
    _write(root / "R", rights)
    return root, calib, truth


def _error(capsys, argv):
    assert main(argv=argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"jvtrack stereo {argv[1]}: error:"), err
    assert "Traceback" not in err[0]
    return err[0]


def test_register_then_track(files, capsys):
    root, calib, truth = files
    table = root / "table.json"
    assert main(argv=["stereo", "register", "--calib", str(calib), "--left",
                      str(root / "reg" / "0000.png"), "--right", str(root / "reg" / "0001.png"),
                      "--out", str(table)]) == 0
    reg = json.loads(table.read_text())
    assert reg["left"]["rms_px"] < 0.5 and len(reg["left"]["residuals_px"]) == 16
    out = root / "out" / "traj.csv"
    assert main(argv=["stereo", "track", "--calib", str(calib), "--table", str(table),
                      "--left", str(root / "L"), "--right", str(root / "R"), "--out", str(out),
                      "--tip-offset", "90", "--smooth", "kalman", "--fps", "30"]) == 0
    with open(out) as f:
        rows = list(csv.DictReader(f))
    header = list(rows[0])
    assert tuple(header[:18]) == schema.COLUMNS
    assert header[18:] == ["t", "smooth_x", "smooth_y", "smooth_z", "capture_time"]
    assert len(rows) == 6 and all(r["ok"] == "1" for r in rows)
    tip = np.array([[float(r[f"tip_{a}"]) for a in "xyz"] for r in rows])
    assert np.linalg.norm(tip - truth.tip, axis=-1).max() < 1.0
    red = np.array([[float(r[f"red_{a}"]) for a in "xyz"] for r in rows])
    assert np.linalg.norm(red - truth.leds[:, 0], axis=-1).max() < 0.5
    assert float(rows[3]["t"]) == pytest.approx(0.1)
    msgs = schema.read_trajectory(out)
    assert msgs[0]["tip"] == pytest.approx([float(rows[0][c]) for c in schema.SMOOTH_COLUMNS])


def test_track_bad_inputs(files, capsys, tmp_path):
    root, calib, _ = files
    out = str(tmp_path / "t.csv")
    base = ["stereo", "track", "--calib", str(calib), "--out", out]
    mono = tmp_path / "mono.json"
    mono.write_text(json.dumps({"rms": 0.3, "K": np.eye(3).tolist(), "dist": [0] * 5,
                                "image_size": [1280, 720]}))
    msg = _error(capsys, ["stereo", "track", "--calib", str(mono), "--left", str(root / "L"),
                          "--right", str(root / "R"), "--out", out])
    assert "not a stereo calibration" in msg
    short = _write(tmp_path / "short", [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB)
                                        for p in sorted((root / "R").iterdir())[:5]])
    assert "6 frames but right has 5" in _error(
        capsys, base + ["--left", str(root / "L"), "--right", str(short)])
    small = _write(tmp_path / "small", [np.zeros((360, 640, 3), np.uint8)] * 6)
    assert "640x360" in _error(capsys, base + ["--left", str(root / "L"), "--right",
                                               str(small)])
    bad = tmp_path / "bad.mp4"
    bad.write_text("not a video")
    assert "bad.mp4" in _error(capsys, base + ["--left", str(bad), "--right", str(root / "R")])
    # a camera index with no camera behind it (this machine has none: index 97 never opens)
    assert "left: camera 97 cannot be opened" in _error(
        capsys, base + ["--left", "97", "--right", "98"])
    assert "left is a camera index but right is a file or folder" in _error(
        capsys, base + ["--left", "97", "--right", str(root / "R")])
    other = tmp_path / "other.json"
    d = json.loads(calib.read_text())
    d["T"] = [t * 1.01 for t in d["T"]]
    other.write_text(json.dumps(d))
    table = tmp_path / "table.json"
    assert main(argv=["stereo", "register", "--calib", str(calib), "--left",
                      str(root / "reg" / "0000.png"), "--right", str(root / "reg" / "0001.png"),
                      "--out", str(table)]) == 0
    capsys.readouterr()
    assert "another calibration" in _error(
        capsys, ["stereo", "track", "--calib", str(other), "--table", str(table), "--left",
                 str(root / "L"), "--right", str(root / "R"), "--out", out])
    assert "not found" in _error(capsys, ["stereo", "register", "--calib", str(calib),
                                          "--left", str(tmp_path / "x.png"), "--right",
                                          str(tmp_path / "y.png"), "--out", str(table)])


def test_track_two_cameras(files, capsys, monkeypatch, fake_camera):
    """Camera indices: the CSV's capture_time is the grab's Unix time, and a pair that one
    camera dropped is left out, its frame number skipped (tests/stereo/test_sources.py for
    the policy itself)."""
    from jvtrack.stereo import sources
    root, calib, truth = files
    frames = {side: [cv2.imread(str(p)) for p in sorted((root / side).iterdir())]
              for side in "LR"}
    cams = {"0": fake_camera(frames["L"]), "1": fake_camera(frames["R"], fail_grab={2})}
    monkeypatch.setattr(sources, "_open_camera", lambda spec, side: cams[spec])
    out = root / "cams" / "traj.csv"
    before = time.time()
    assert main(argv=["stereo", "track", "--calib", str(calib), "--left", "0", "--right", "1",
                      "--out", str(out), "--tip-offset", "90"]) == 0
    after = time.time()
    n = sources.MAX_DROPS_IN_A_ROW  # then both cameras ran out of frames
    printed = capsys.readouterr()
    assert (f"dropped {1 + n} camera pairs (a failed grab or retrieve: left {n}, right "
            f"{1 + n})") in printed.out
    assert f"the input stopped early: the left and right camera delivered no frame for {n} " \
        "pairs in a row" in printed.err
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[-1] == "capture_time"
    assert [int(r["frame"]) for r in rows] == [0, 1, 3, 4, 5]
    stamps = [float(r["capture_time"]) for r in rows]
    assert before <= stamps[0] and stamps == sorted(stamps) and stamps[-1] <= after
    assert all(r["ok"] == "1" for r in rows)  # the frames of one grab stay together
    assert cams["0"].released and cams["1"].released


def test_busy_port(files, capsys, tmp_path):
    pytest.importorskip("jvtrack.server")
    root, calib, _ = files
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        msg = _error(capsys, ["stereo", "track", "--calib", str(calib), "--left",
                              str(root / "L"), "--right", str(root / "R"), "--out",
                              str(tmp_path / "t.csv"), "--serve", f"127.0.0.1:{port}"])
        assert "busy" in msg
        msg = _error(capsys, ["stereo", "serve", "--replay", str(tmp_path / "none.csv"),
                              "--port", str(port)])
        assert "not found" in msg


def test_demo_contract(tmp_path, capsys, scene):
    out = tmp_path / "demo"
    assert main(argv=["stereo", "demo", "--out", str(out), "--frames", "20"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    for key in ("frames", "tracked_fraction", "tip_rmse_mm", "led_rmse_mm", "pairs_per_second"):
        assert key in m
    assert m["frames"] == 20 and m["tracked_fraction"] == 1.0
    assert m["tip_rmse_mm"] < 0.6 and m["wrong_tip_ok_frames"] == 0
    for name in ("trajectory.csv", "tip_path.png", "errors.png", "stereo.mp4", "table.json",
                 "pivot.json", "left.mp4", "right.mp4", "stereo.json"):
        assert (out / name).stat().st_size > 0
    for name, frames in (("stereo.mp4", 20), ("left.mp4", 20), ("right.mp4", 20)):
        cap = cv2.VideoCapture(str(out / name))
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == frames, name
        assert int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)) == 1280  # stereo.mp4: two half frames
        cap.release()
    stereo = rig.load_rig(out / "stereo.json")  # the file 'calibrate stereo' writes
    assert rig.fingerprint(stereo) == rig.fingerprint(scene.rig)
    printed = capsys.readouterr().out
    assert "20 pairs" in printed
    # the printed 'stereo track' command, run on the written inputs, gives trajectory.csv
    command, = [line.split(": ", 1)[1] for line in printed.splitlines()
                if line.startswith("to track the same inputs from the files: ")]
    argv = shlex.split(command)
    assert argv[:3] == ["jvtrack", "stereo", "track"]
    assert main(argv=argv[1:]) == 0
    rows = csv.DictReader((out / "trajectory.csv").read_text().splitlines())
    ok = sum(row["ok"] == "1" for row in rows)
    assert f"tracked {ok} of 20 pairs" in capsys.readouterr().out
    assert (out / "tracked.csv").read_text() == (out / "trajectory.csv").read_text()


def test_off_loopback_without_token_names_the_flags(capsys, tmp_path):
    """The server's rule in the command line's words, checked before any file is read."""
    msg = _error(capsys, ["stereo", "serve", "--replay", str(tmp_path / "none.csv"),
                          "--host", "0.0.0.0"])
    assert "--host 0.0.0.0" in msg and "--token" in msg and "token=" not in msg
    msg = _error(capsys, ["stereo", "track", "--calib", str(tmp_path / "none.json"), "--left",
                          "l", "--right", "r", "--out", str(tmp_path / "t.csv"), "--serve",
                          "0.0.0.0:8765"])
    assert "--serve 0.0.0.0" in msg and "--token" in msg
    msg = _error(capsys, ["stereo", "serve", "--replay", str(tmp_path / "none.csv"),
                          "--token", ""])
    assert "--token must not be empty" in msg


def test_igtl_option(capsys, tmp_path):
    """--igtl [HOST:]PORT: a bad value is named; a replay served once over OpenIGTLink too
    (tests/server/test_igtl_server.py checks what a client receives)."""
    for bad in ("host:", "12x", ":18944", "70000"):
        msg = _error(capsys, ["stereo", "serve", "--replay", str(tmp_path / "none.csv"),
                              "--igtl", bad])
        assert "--igtl expects [HOST:]PORT" in msg, msg
    path = tmp_path / "traj.csv"
    row = {c: float("nan") for c in schema.COLUMNS}
    row.update(frame=0, ok=False, reason="missing", t=0.0)
    schema.write_trajectory(path, [row])
    assert main(argv=["stereo", "serve", "--replay", str(path), "--port", "0", "--once",
                      "--igtl", "0"]) == 0
    err = capsys.readouterr().err
    assert "OpenIGTLink at 127.0.0.1:" in err and "ScalpelTipToTable" in err
