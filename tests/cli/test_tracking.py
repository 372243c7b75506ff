"""`jvtrack demo | track | eval | sweep` on small inputs: outputs, and errors named."""
import json
import re

import cv2
import numpy as np
import pytest

from jvtrack import cli, sequences, synthetic


@pytest.fixture(scope="module")
def small():
    """A 24-frame 96x128 synthetic sequence."""
    return synthetic.make_sequence(num_frames=24, height=96, width=128, seed=3)


@pytest.fixture(scope="module")
def otb_folder(tmp_path_factory, small):
    """The small sequence as an OTB folder (img/NNNN.jpg, 1-based groundtruth_rect.txt)."""
    root = tmp_path_factory.mktemp("otb")
    seq = root / "Small"
    (seq / "img").mkdir(parents=True)
    for i, frame in enumerate(small.frames):
        cv2.imwrite(str(seq / "img" / f"{i + 1:04d}.jpg"), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    sequences.write_boxes(seq / "groundtruth_rect.txt", small.boxes)
    return root


def test_help_lists_commands(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv=["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for command in ("demo", "track", "eval", "sweep", "calibrate", "ba"):
        assert command in out


def test_demo_writes_report(tmp_path, capsys):
    assert cli.main(argv=["demo", "--out", str(tmp_path)]) == 0
    for name in ("demo.mp4", "success.png", "precision.png", "metrics.json", "metrics.md",
                 "boxes.txt"):
        assert (tmp_path / name).stat().st_size > 0, name
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert "color" in json.dumps(metrics)
    assert "AUC" in capsys.readouterr().out
    cap = cv2.VideoCapture(str(tmp_path / "demo.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == synthetic.make_sequence().frames.shape[0]


def test_track_video(tmp_path, small, capsys):
    video = tmp_path / "clip.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 25, (128, 96))
    for frame in small.frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    writer.release()
    box = ",".join(f"{v:.1f}" for v in small.boxes[0])
    out = tmp_path / "out"
    assert cli.main(argv=["track", str(video), "--box", box, "--out", str(out)]) == 0
    boxes = sequences.read_groundtruth(out / "clip_color.txt", one_based=True)
    assert boxes.shape == (24, 4)
    np.testing.assert_allclose(boxes[0], small.boxes[0], atol=0.01)
    assert (out / "clip_color.mp4").stat().st_size > 0
    printed = capsys.readouterr().out
    assert "tracked 24 frames" in printed
    verdict = r"\((tracked|may be tracked|cannot be tracked)\)"
    assert re.search(r"track-ability at init: -?\d\.\d{3} " + verdict, printed)


def test_track_errors_name_the_problem(tmp_path, capsys):
    assert cli.main(argv=["track", str(tmp_path / "missing.mp4"), "--box", "1,2,3,4"]) == 2
    assert "missing.mp4" in capsys.readouterr().err
    broken = tmp_path / "broken.mp4"
    broken.write_bytes(b"not a video")
    assert cli.main(argv=["track", str(broken), "--box", "1,2,3,4", "--out", str(tmp_path)]) == 2
    assert "broken.mp4" in capsys.readouterr().err


def test_eval_folder(tmp_path, otb_folder, capsys):
    assert cli.main(argv=["eval", str(otb_folder), "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "metrics.json").read_text())
    assert "Small" in json.dumps(summary)
    assert (tmp_path / "success.png").exists() and (tmp_path / "Small_color.txt").exists()
    assert "Small" in capsys.readouterr().out


def test_sweep_folder(tmp_path, otb_folder):
    argv = ["sweep", str(otb_folder), "--param", "a=0.25,0.5", "--out", str(tmp_path)]
    assert cli.main(argv=argv) == 0
    table = json.loads((tmp_path / "sweep.json").read_text())
    assert table["sequences"] == ["Small"]
    assert table["settings"] == [{"a": 0.25}, {"a": 0.5}]
    assert np.all((np.asarray(table["auc"]) >= 0) & (np.asarray(table["auc"]) <= 1))
    assert (tmp_path / "sweep.png").exists()


def test_sweep_rejects_bad_param(otb_folder):
    with pytest.raises(SystemExit, match="NAME=v1,v2"):
        cli.main(argv=["sweep", str(otb_folder), "--param", "a=x,y"])
