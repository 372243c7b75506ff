"""`jvtrack demo | track | eval | sweep` on small inputs: outputs, progress, the video legend, and
every bad input: exit status 2, one line naming the problem, no traceback, nothing written.

The sequences share one frame size (96x128), so the compiled trackers are shared by the tests.
"""
import json
import re

import cv2
import numpy as np
import pytest

from jvtrack import sequences, synthetic


@pytest.fixture(scope="module")
def small():
    """A 24-frame 96x128 synthetic sequence."""
    return synthetic.make_sequence(num_frames=24, height=96, width=128, seed=3)


@pytest.fixture(scope="module")
def otb_folder(tmp_path_factory, small, write_otb):
    """The small sequence as an OTB folder (img/NNNN.jpg, 1-based groundtruth_rect.txt)."""
    root = tmp_path_factory.mktemp("otb")
    write_otb(root, "Small", small.frames, small.boxes)
    return root


@pytest.fixture(scope="module")
def video(tmp_path_factory, small):
    path = tmp_path_factory.mktemp("video") / "clip.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 25, (128, 96))
    for frame in small.frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    writer.release()
    return path


def assert_user_error(ran, command, *needles):
    """Exit status 2 and one line ``jvtrack <command>: error: ...`` naming every needle."""
    assert ran.status == 2, (ran.out, ran.err)
    assert "Traceback" not in ran.err
    lines = ran.err.strip().splitlines()
    assert len(lines) == 1, ran.err
    assert lines[0].startswith(f"jvtrack {command}: error: "), lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def legend_colors(path):
    """Mean BGR of the legend's first and second color swatch in a video's first frame (rows
    2-11 and 15-24 at 96x128, 2-13 and 17-28 at 240x320; columns 3-12)."""
    cap = cv2.VideoCapture(str(path))
    ok, frame = cap.read()
    cap.release()
    assert ok
    first, second = frame[4:9, 5:10], frame[18:22, 5:10]
    return first.reshape(-1, 3).mean(0), second.reshape(-1, 3).mean(0)


def is_color(bgr, target):
    return np.linalg.norm(np.asarray(bgr) - target) < 80


def test_help_lists_commands_and_version(run_cli):
    ran = run_cli("--help")
    assert ran.status == 0
    for command in ("demo", "track", "eval", "sweep", "calibrate", "ba"):
        assert command in ran.out
    ran = run_cli("--version")
    assert ran.status == 0 and re.fullmatch(r"jvtrack \d+\.\d+\.\d+\S*\n", ran.out)


@pytest.mark.parametrize("command", ["demo", "track"])
def test_help_says_which_box_is_which(run_cli, command):
    ran = run_cli(command, "--help")
    text = " ".join(ran.out.split())
    assert "tracker's box in red and the ground truth in green" in text


def test_demo_writes_report(tmp_path, run_cli):
    ran = run_cli("demo", "--out", tmp_path)
    assert ran.status == 0, ran.err
    for name in ("demo.mp4", "success.png", "precision.png", "metrics.json", "metrics.md",
                 "boxes.txt"):
        assert (tmp_path / name).stat().st_size > 0, name
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert "color" in json.dumps(metrics)
    assert "AUC" in ran.out
    # the first frame's score is a prediction; the demo also shows its lowest along the truth
    match = re.search(r"track-ability at init: (-?\d\.\d{3}) .*lowest along the ground truth: "
                      r"(-?\d\.\d{3}) \(.*\) at frame (\d+)", ran.out)
    assert match and float(match[2]) < float(match[1]) and 0 < int(match[3]) < 150
    cap = cv2.VideoCapture(str(tmp_path / "demo.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == synthetic.make_sequence().frames.shape[0]
    red, green = legend_colors(tmp_path / "demo.mp4")
    assert is_color(red, (0, 0, 255)) and is_color(green, (0, 255, 0))


def test_track_video(tmp_path, small, video, run_cli, bars_at_once):
    box = ",".join(f"{v:.1f}" for v in small.boxes[0])
    out = tmp_path / "out"
    ran = run_cli("track", video, "--box", box, "--box-format", "zero", "--out", out)
    assert ran.status == 0, ran.err
    boxes = sequences.read_groundtruth(out / "clip_color.txt", one_based=True)
    assert boxes.shape == (24, 4)
    np.testing.assert_allclose(boxes[0], small.boxes[0], atol=0.01)
    assert (out / "clip_color.mp4").stat().st_size > 0
    assert "tracked 24 frames" in ran.out
    verdict = r"\((tracked|may be tracked|cannot be tracked)\)"
    assert re.search(r"track-ability at init: -?\d\.\d{3} " + verdict, ran.out)
    assert re.search(r"tracking clip \(color\): 100%.*24/24", ran.err)  # the bar has a total
    # compiled before the bar starts, so the bar's time left is the tracking's
    assert ran.err.index("tracking clip (color): compiling") < ran.err.index("tracking clip "
                                                                            "(color): 100%")
    assert re.search(r"writing clip_color.mp4: 100%.*24/24", ran.err)
    red, green = legend_colors(out / "clip_color.mp4")  # a video has no truth: tracker only
    assert is_color(red, (0, 0, 255)) and not is_color(green, (0, 255, 0))


def test_track_folder_draws_its_ground_truth(tmp_path, otb_folder, run_cli):
    ran = run_cli("track", otb_folder / "Small", "--out", tmp_path)
    assert ran.status == 0, ran.err
    red, green = legend_colors(tmp_path / "Small_color.mp4")
    assert is_color(red, (0, 0, 255)) and is_color(green, (0, 255, 0))


def test_track_box_with_negative_numbers(tmp_path, otb_folder, run_cli):
    ran = run_cli("track", otb_folder / "Small" / "img", "--box", "-20,-20,30,30", "--no-video",
                  "--out", tmp_path)
    assert ran.status == 0, ran.err
    boxes = sequences.read_groundtruth(tmp_path / "img_color.txt", one_based=True)
    np.testing.assert_array_equal(boxes[0], [-21, -21, 30, 30])  # otb: 1-based
    assert (tmp_path / "img_color.txt").read_text().splitlines()[1] == "-20,-20,30,30"


@pytest.mark.parametrize("box_format, shift", [("otb", 0), ("zero", 1)])
def test_box_format_one_convention(tmp_path, otb_folder, run_cli, box_format, shift):
    """A ground-truth row copied into --box is the ground truth's box in the default (otb)
    convention; --box-format zero reads it 0-based (1 px off), and the box file is written in
    the convention it states in its header."""
    gt_file = otb_folder / "Small" / "groundtruth_rect.txt"
    row = next(line for line in gt_file.read_text().splitlines() if not line.startswith("#"))
    ran = run_cli("track", otb_folder / "Small" / "img", "--box", row, "--box-format", box_format,
                  "--no-video", "--out", tmp_path)
    assert ran.status == 0, ran.err
    assert f"({box_format}: " in ran.out  # the convention is said, with the box used
    written = (tmp_path / "img_color.txt").read_text().splitlines()
    assert written[0].startswith("#") and ("1-based" if box_format == "otb" else "0-based") in \
        written[0]
    assert np.allclose([float(v) for v in written[1].split(",")],
                       [float(v) for v in row.split(",")])  # as given, in the given convention
    truth = sequences.read_groundtruth(gt_file, one_based=True)[0]
    first = sequences.read_groundtruth(tmp_path / "img_color.txt", one_based=True)[0]
    np.testing.assert_allclose(first[:2], truth[:2] + shift, atol=1e-4)
    np.testing.assert_allclose(first[2:], truth[2:], atol=1e-4)


def test_track_errors_name_the_problem(tmp_path, run_cli):
    ran = run_cli("track", tmp_path / "missing.mp4", "--box", "1,2,3,4", "--out", tmp_path / "o")
    assert_user_error(ran, "track", "missing.mp4")
    broken = tmp_path / "broken.mp4"
    broken.write_bytes(b"not a video")
    ran = run_cli("track", broken, "--box", "1,2,3,4", "--out", tmp_path / "o")
    assert_user_error(ran, "track", "broken.mp4")
    assert not (tmp_path / "o").exists()


def test_track_needs_a_box_names_the_flag(tmp_path, video, otb_folder, run_cli):
    ran = run_cli("track", video, "--out", tmp_path / "o")
    assert_user_error(ran, "track", str(video), "a video needs the first box", "--box")
    ran = run_cli("track", otb_folder / "Small" / "img", "--out", tmp_path / "o")
    assert_user_error(ran, "track", "a folder without ground truth", "--box")
    ran = run_cli("track", video, "--box", "1,2,3", "--out", tmp_path / "o")
    assert_user_error(ran, "track", "--box must be 4")
    assert not (tmp_path / "o").exists()


def test_track_out_is_a_file(tmp_path, video, run_cli):
    taken = tmp_path / "taken"
    taken.write_text("mine")
    ran = run_cli("track", video, "--box", "1,2,30,30", "--out", taken)
    assert_user_error(ran, "track", "--out", str(taken), "existing file")
    assert taken.read_text() == "mine"


def test_track_out_holds_a_folder_named_like_an_output(tmp_path, video, run_cli):
    (tmp_path / "clip_color.mp4").mkdir()
    ran = run_cli("track", video, "--box", "1,2,30,30", "--out", tmp_path)
    assert_user_error(ran, "track", "--out", "clip_color.mp4", "is a folder")
    assert not (tmp_path / "clip_color.txt").exists()


def test_demo_and_eval_out_is_a_file(tmp_path, otb_folder, run_cli):
    taken = tmp_path / "taken"
    taken.write_text("mine")
    assert_user_error(run_cli("demo", "--out", taken), "demo", "--out", "existing file")
    assert_user_error(run_cli("eval", otb_folder, "--out", taken), "eval", "--out",
                      "existing file")
    (tmp_path / "e").mkdir()
    (tmp_path / "e" / "metrics.json").mkdir()
    assert_user_error(run_cli("eval", otb_folder, "--out", tmp_path / "e"), "eval",
                      "metrics.json", "is a folder")
    assert taken.read_text() == "mine" and list((tmp_path / "e").iterdir()) == [
        tmp_path / "e" / "metrics.json"]


def test_out_under_a_file(tmp_path, run_cli):
    (tmp_path / "file").write_text("")
    ran = run_cli("demo", "--out", tmp_path / "file" / "sub")
    assert_user_error(ran, "demo", "--out", "is a file, not a folder")


def test_eval_folder(tmp_path, otb_folder, run_cli, bars_at_once):
    ran = run_cli("eval", otb_folder, "--out", tmp_path)
    assert ran.status == 0, ran.err
    summary = json.loads((tmp_path / "metrics.json").read_text())
    assert "Small" in json.dumps(summary)
    assert (tmp_path / "success.png").exists() and (tmp_path / "Small_color.txt").exists()
    assert "Small" in ran.out
    assert re.search(r"eval color: 100%.*1/1 .*sequence", ran.err)  # counts sequences


def test_sweep_folder(tmp_path, otb_folder, run_cli, bars_at_once):
    ran = run_cli("sweep", otb_folder, "--param", "a=0.25,0.5", "--out", tmp_path)
    assert ran.status == 0, ran.err
    table = json.loads((tmp_path / "sweep.json").read_text())
    assert table["sequences"] == ["Small"]
    assert table["settings"] == [{"a": 0.25}, {"a": 0.5}]
    assert np.all((np.asarray(table["auc"]) >= 0) & (np.asarray(table["auc"]) <= 1))
    assert (tmp_path / "sweep.png").exists()
    assert re.search(r"loading: 100%.*1/1 .*sequence", ran.err)
    assert "sweep: 2 settings x 1 sequences (48 frames)" in ran.err
    # the default setting (a = 0.5) scores what eval scores
    assert run_cli("eval", otb_folder, "--out", tmp_path / "eval").status == 0
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert table["auc"][1][0] == metrics["color"]["sequences"]["Small"]["auc"]
    assert table["precision20"][1][0] == metrics["color"]["sequences"]["Small"]["precision20"]


@pytest.mark.parametrize("param, needles", [
    ("a=x,y", ["--param 'a=x,y'", "NAME=v1,v2"]),
    ("a", ["--param 'a'", "NAME=v1,v2"]),
    ("nosuch=1,2", ["unknown parameter 'nosuch'"]),
])
def test_sweep_rejects_bad_param(tmp_path, param, needles, run_cli):
    # checked before the (missing) sequences are looked for
    ran = run_cli("sweep", tmp_path / "nodata", "--param", param, "--out", tmp_path / "o")
    assert_user_error(ran, "sweep", *needles)
    assert not (tmp_path / "o").exists()


def test_localizer_options_are_checked_before_the_work(tmp_path, otb_folder, run_cli):
    ran = run_cli("eval", otb_folder, "--localizer", "regression", "--out", tmp_path / "o")
    assert_user_error(ran, "eval", "--localizer", "--method color has none", "--method concept")
    ran = run_cli("sweep", otb_folder, "--param", "a=0.5", "--weights", "w.npz",
                  "--out", tmp_path / "o")
    assert_user_error(ran, "sweep", "--weights", "--method concept")
    ran = run_cli("track", otb_folder / "Small", "--method", "concept", "--localizer",
                  "correlation", "--weights", "w.npz", "--out", tmp_path / "o")
    assert_user_error(ran, "track", "--weights w.npz", "correlation localizer",
                      "--localizer regression")
    ran = run_cli("track", otb_folder / "Small", "--method", "concept", "--localizer",
                  "regression", "--weights", tmp_path / "missing.npz", "--out", tmp_path / "o")
    assert_user_error(ran, "track", f"--weights {tmp_path / 'missing.npz'}", "not found")
    assert not (tmp_path / "o").exists()


def test_help_says_the_default_localizer(run_cli):
    from jvtrack.trackers import concept

    for command in ("track", "eval", "sweep"):
        text = " ".join(run_cli(command, "--help").out.split())
        assert "--localizer {correlation,regression,siamese,fused}" in text
        assert f"default: {concept.DEFAULT.localizer}" in text and "--weights FILE" in text


def test_localizer_and_weights_reach_the_concept_tracker(tmp_path, monkeypatch):
    """--localizer regression|siamese|fused --weights FILE: the tracker gets that config and the
    file's weights; by default the default localizer and the shipped files."""
    import argparse

    import jax

    from jvtrack.cli import tracking
    from jvtrack.networks import localizer, siamese
    from jvtrack.networks import weights as weight_files
    from jvtrack.trackers import concept

    shipped = weight_files.load_tree(concept.LOCALIZER_FILE, localizer.shapes())
    changed = jax.tree.map(lambda a: np.asarray(a) * 0.5, shipped)
    path = tmp_path / "localizer.npz"
    weight_files.save_tree(path, changed)
    args = argparse.Namespace(method="concept", localizer="regression", weights=str(path))
    options = tracking.tracker_options(args)
    assert options["config"] == concept.ConceptConfig(localizer="regression")
    for got, want in zip(jax.tree.leaves(options["weights"].localizer), jax.tree.leaves(changed)):
        np.testing.assert_array_equal(np.asarray(got), want)
    # --localizer siamese|fused --weights FILE: the file's head
    head = jax.tree.map(lambda a: np.asarray(a) * 0.5,
                        weight_files.load_tree(concept.SIAMESE_FILE, siamese.shapes()))
    weight_files.save_tree(tmp_path / "siamese.npz", head)
    for name in ("siamese", "fused"):
        options = tracking.tracker_options(argparse.Namespace(
            method="concept", localizer=name, weights=str(tmp_path / "siamese.npz")))
        assert options["config"].localizer == name
        for got, want in zip(jax.tree.leaves(options["weights"].siamese),
                             jax.tree.leaves(head)):
            np.testing.assert_array_equal(np.asarray(got), want)
    # the default: the default localizer and the shipped files
    options = tracking.tracker_options(argparse.Namespace(method="concept", localizer=None,
                                                          weights=None))
    assert options["config"].localizer == concept.DEFAULT.localizer
    leaf = jax.tree.leaves(options["weights"].localizer)[0]
    np.testing.assert_array_equal(np.asarray(leaf), np.asarray(jax.tree.leaves(shipped)[0]))


def test_concept_tracker_says_what_it_loads(tmp_path, otb_folder, run_cli, monkeypatch):
    from jvtrack.trackers import concept

    def stop(**_):
        raise ValueError("stopped after the message")

    monkeypatch.setattr(concept, "load_weights", stop)
    ran = run_cli("sweep", otb_folder, "--param", "update_rate=0.5", "--method", "concept",
                  "--out", tmp_path / "o")
    assert ran.status == 2
    loading, error = ran.err.strip().splitlines()
    assert "loading the EfficientNet-Lite0 backbone" in loading
    # the default localizer reads the shipped Siamese head
    assert "efficientnet-lite0" in loading and "siamese.npz" in loading
    assert error.endswith("stopped after the message")
