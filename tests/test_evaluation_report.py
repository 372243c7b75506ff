"""Reports (plots, Markdown/JSON tables) and annotated videos are written and read back."""

import json
import math

import cv2
import numpy as np
import pytest

from jvtrack.evaluation import metrics_to_dict, sequence_metrics
from jvtrack.evaluation_report import SequenceResult, markdown_table, summary, write_report
from jvtrack.video import write_annotated_video

T, H, W = 12, 48, 64


@pytest.fixture(scope="module")
def results():
    gt = np.tile(np.float32([10, 8, 20, 16]), (T, 1))
    gt[:, 0] += np.arange(T)
    gt2 = gt.copy()
    gt2[9:] = np.nan  # partially annotated
    shifted = gt + np.float32([3, 0, 0, 0])
    stay = np.repeat(gt[:1], T, axis=0)
    run = lambda name, p, g, fps: SequenceResult(name, p, g, sequence_metrics(p, g), fps)
    return {
        "shifted": [run("a", shifted, gt, T / 0.01), run("b", shifted, gt2, T / 0.03)],
        "stay": [run("a", stay, gt, math.nan), run("b", stay, gt2, math.nan)],
    }


def test_summary_and_markdown(results):
    s = summary(results)
    a = s["shifted"]["sequences"]["a"]
    assert a["auc"] == pytest.approx(metrics_to_dict(results["shifted"][0].metrics)["auc"])
    assert a["fps"] == pytest.approx(T / 0.01)
    assert s["shifted"]["sequences"]["b"]["evaluated_frames"] == 9
    mean = s["shifted"]["mean"]
    assert mean["fps"] == pytest.approx(2 * T / 0.04)  # all frames over all seconds
    assert mean["auc"] == pytest.approx((a["auc"] + s["shifted"]["sequences"]["b"]["auc"]) / 2)
    assert math.isnan(s["stay"]["mean"]["fps"])
    md = markdown_table(results)
    assert "### shifted" in md and "### stay" in md and "### mean over sequences" in md
    assert "| **mean** |" in md and "| b | 9 |" in md
    assert f"{mean['auc']:.3f}" in md


def test_write_report(tmp_path, results):
    files = write_report(tmp_path / "rep", results, title="test")
    for png in (files.success_plot, files.precision_plot):
        img = cv2.imread(str(png))
        assert img is not None and img.shape[0] > 200 and img.shape[1] > 200
    data = json.loads(files.table_json.read_text())
    assert set(data) == {"shifted", "stay"}
    assert data["stay"]["mean"]["fps"] is None  # NaN stored as null
    assert (
        len(data["shifted"]["mean"]["success"]) == 21
        and len(data["shifted"]["mean"]["precision"]) == 51
    )
    assert files.table_markdown.read_text() == markdown_table(results)


def _frames():
    rng = np.random.default_rng(0)
    return rng.integers(0, 60, (T, H, W, 3), dtype=np.uint8)


def test_mp4_frame_count_and_boxes(tmp_path):
    frames = _frames()
    boxes = np.tile(np.float32([10, 8, 20, 16]), (T, 1))
    boxes[3] = np.nan  # skipped, no error
    path = tmp_path / "v" / "out.mp4"
    assert write_annotated_video(path, iter(frames), boxes, gt=boxes + 2, fps=10) == T
    cap = cv2.VideoCapture(str(path))
    read = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        read.append(f)
    assert len(read) == T and read[0].shape == (H, W, 3)
    b, g, r = read[0][8, 20].astype(int)  # top edge of the predicted box: red
    assert r > 150 and g < 100
    b, g, r = read[0][10 + 8, 12].astype(int)  # left edge of the gt box (x = 12): green
    assert g > 150 and r < 120


def test_gif(tmp_path):
    frames = _frames()
    boxes = np.tile(np.float32([10, 8, 20, 16]), (T, 1))
    path = tmp_path / "out.gif"
    assert write_annotated_video(path, frames, boxes) == T
    ok, animation = cv2.imreadanimation(str(path))
    assert ok and len(animation.frames) == T and animation.frames[0].shape[:2] == (H, W)
    assert (
        write_annotated_video(tmp_path / "short.gif", frames, boxes[:5]) == 5
    )  # fewer boxes: fewer frames


def test_video_errors(tmp_path):
    frames = _frames()
    with pytest.raises(ValueError, match=r"\(T, 4\)"):
        write_annotated_video(tmp_path / "x.mp4", frames, np.zeros((T, 3)))
    with pytest.raises(ValueError, match="shape of boxes"):
        write_annotated_video(tmp_path / "x.mp4", frames, np.zeros((T, 4)), gt=np.zeros((T - 1, 4)))
    with pytest.raises(ValueError, match="no frames"):
        write_annotated_video(tmp_path / "x.mp4", [], np.zeros((T, 4)))
    with pytest.raises(ValueError, match="frame 1: size"):
        write_annotated_video(tmp_path / "x.mp4", [frames[0], frames[1, :20]], np.zeros((T, 4)))
