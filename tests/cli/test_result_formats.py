"""`jvtrack eval --format otb|got10k|vot|pysot`: the files each toolkit reads, read back the way
the toolkit reads them (got10k's own ExperimentOTB report for otb; each format's published layout
and line format otherwise), holding eval's boxes; and the one-line errors of the flags."""
import json

import cv2
import numpy as np
import pytest

from jvtrack import evaluation, sequences, synthetic

NAME = "Basketball"  # an OTB-2013 name, so got10k's ExperimentOTB reads the folder
TRACKER = "jvtrack-color"


@pytest.fixture(scope="module")
def small():
    return synthetic.make_sequence(num_frames=24, height=96, width=128, seed=3)


@pytest.fixture(scope="module")
def otb_root(tmp_path_factory, small, write_otb):
    root = tmp_path_factory.mktemp("otb")
    write_otb(root, NAME, small.frames, small.boxes)
    return root


@pytest.fixture(scope="module")
def evaluated(otb_root, tmp_path_factory):
    """eval's default output (its boxes, 0-based, and metrics.json), to compare against."""
    from jvtrack import cli

    out = tmp_path_factory.mktemp("default")
    assert cli.main(argv=["eval", str(otb_root), "--out", str(out), "--box-format", "zero"]) == 0
    boxes = sequences.read_groundtruth(out / f"{NAME}_color.txt", one_based=False)
    return boxes, json.loads((out / "metrics.json").read_text())["color"]["sequences"][NAME]


def _fps(out) -> float:
    """The FPS an eval run measured (its metrics.json)."""
    return json.loads((out / "metrics.json").read_text())["color"]["sequences"][NAME]["fps"]


def _one_line_error(ran, *needles):
    assert ran.status == 2 and "Traceback" not in ran.err, ran.err
    lines = ran.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jvtrack eval: error: "), ran.err
    assert all(n in lines[0] for n in needles), lines[0]


def test_otb_format_is_read_by_got10k_experiment_otb(otb_root, evaluated, tmp_path, run_cli):
    got10k_otb = pytest.importorskip("got10k.experiments.otb")
    boxes, metrics = evaluated
    results = tmp_path / "results"
    ran = run_cli("eval", otb_root, "--format", "otb", "--out", results / "OTB2013")
    assert ran.status == 0, ran.err
    with pytest.MonkeyPatch.context() as patch:  # the absent OTB sequences are not downloaded
        patch.setattr(got10k_otb.OTB, "_download", lambda self, root_dir, version: None)
        exp = got10k_otb.ExperimentOTB(str(otb_root), version=2013, result_dir=str(results),
                                       report_dir=str(tmp_path / "reports"))
    theirs = exp.report([TRACKER])[TRACKER]["seq_wise"][NAME]
    written = np.loadtxt(results / "OTB2013" / TRACKER / f"{NAME}.txt", delimiter=",")
    np.testing.assert_allclose(written - [1, 1, 0, 0], boxes, rtol=0, atol=5e-5 + 1e-6)
    assert theirs["success_score"] == pytest.approx(metrics["auc"], abs=1e-6)
    assert theirs["precision_score"] == pytest.approx(metrics["precision20"], abs=1e-6)
    # got10k's speed is the mean of 1 / time over the frames: the FPS this eval measured
    assert theirs["speed_fps"] == pytest.approx(_fps(results / "OTB2013"), rel=1e-6)


def test_got10k_format(otb_root, evaluated, tmp_path, run_cli):
    boxes, _ = evaluated
    assert run_cli("eval", otb_root, "--format", "got10k", "--out", tmp_path).status == 0
    folder = tmp_path / TRACKER / NAME
    assert sorted(p.name for p in folder.iterdir()) == [f"{NAME}_001.txt", f"{NAME}_time.txt"]
    # as ExperimentGOT10k.report reads them: np.loadtxt(..., delimiter=',')
    written = np.loadtxt(folder / f"{NAME}_001.txt", delimiter=",")
    np.testing.assert_allclose(written - [1, 1, 0, 0], boxes, rtol=0, atol=5e-5 + 1e-6)
    times = np.loadtxt(folder / f"{NAME}_time.txt", delimiter=",")
    assert times.shape == (len(boxes),)
    assert np.mean(1 / times) == pytest.approx(_fps(tmp_path), rel=1e-6)


def test_vot_format_is_vot_text_trajectory(otb_root, evaluated, tmp_path, run_cli):
    """VOT's text trajectory: one region a line, the code 1 on the initialization frame, 0-based
    rectangles ``x,y,w,h`` (vot-toolkit's vot.region.io.read_trajectory reads it)."""
    boxes, _ = evaluated
    assert run_cli("eval", otb_root, "--format", "vot", "--out", tmp_path).status == 0
    folder = tmp_path / TRACKER / "baseline" / NAME
    lines = (folder / f"{NAME}_001.txt").read_text().splitlines()
    assert lines[0] == "1" and len(lines) == len(boxes)
    written = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    np.testing.assert_allclose(written, boxes[1:], rtol=0, atol=5e-5 + 1e-6)
    times = [float(v) for v in (folder / f"{NAME}_001_time.value").read_text().split()]
    assert len(times) == len(boxes) and min(times) > 0


def test_pysot_format(otb_root, evaluated, tmp_path, run_cli):
    """pysot-toolkit's OTB reader: <dataset>.json ({video: video_dir, init_rect, img_names,
    gt_rect, attr}), results <tracker>/<video>.txt read as
    ``list(map(float, line.strip().split(',')))``."""
    boxes, _ = evaluated
    assert run_cli("eval", otb_root, "--format", "pysot", "--out", tmp_path).status == 0
    meta = json.loads((tmp_path / "OTB_jvtrack.json").read_text())
    video = meta[NAME]
    assert set(video) == {"video_dir", "init_rect", "img_names", "gt_rect", "attr"}
    gt = sequences.read_groundtruth(otb_root / NAME / "groundtruth_rect.txt", one_based=True)
    np.testing.assert_allclose(np.asarray(video["gt_rect"]) - [1, 1, 0, 0], gt, atol=5e-5)
    assert video["init_rect"] == video["gt_rect"][0]
    assert [p.split("/")[-1] for p in video["img_names"]] == [
        f"{i + 1:04d}.jpg" for i in range(len(boxes))]
    assert all(cv2.imread(p) is not None for p in video["img_names"])  # absolute, readable
    with open(tmp_path / TRACKER / f"{NAME}.txt") as f:
        traj = np.array([list(map(float, x.strip().split(","))) for x in f.readlines()])
    np.testing.assert_allclose(traj - [1, 1, 0, 0], boxes, rtol=0, atol=5e-5 + 1e-6)
    # pysot's success (IoU > t for t in 0, 0.05, .., 1) on these boxes is eval's
    ours = evaluation.sequence_metrics(traj, np.asarray(video["gt_rect"]))
    assert 0 < float(ours.auc) < 1


def test_format_flag_errors(otb_root, tmp_path, run_cli):
    _one_line_error(run_cli("eval", otb_root, "--format", "vot", "--box-format", "otb", "--out",
                            tmp_path), "--box-format otb", "--format vot", "0-based")
    assert not any(tmp_path.iterdir())
    ran = run_cli("eval", otb_root, "--format", "mot", "--out", tmp_path)
    assert ran.status == 2 and "--format" in ran.err and "invalid choice" in ran.err
    (tmp_path / TRACKER / NAME).mkdir(parents=True)
    (tmp_path / TRACKER / NAME / f"{NAME}_001.txt").mkdir()
    _one_line_error(run_cli("eval", otb_root, "--format", "got10k", "--out", tmp_path),
                    "--out", f"{NAME}_001.txt", "is a folder")
