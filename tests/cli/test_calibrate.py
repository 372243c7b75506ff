"""``jvtrack calibrate mono|stereo``: contract fields, YAML read back by cv2.FileStorage,
the per-view plot, and every bad-input case."""
import glob
import json
import re

import cv2
import numpy as np
import pytest

from jvtrack import cli


def _run(argv):
    """The handler's status, or the ValueError it raises (main would print it, status 2)."""
    args = cli.build_parser().parse_args(argv)
    return args.func(args)


@pytest.fixture
def shared_views(shared_data):
    """``shared_views("left")``: the shared stereo set's image paths of one side, sorted."""
    data = shared_data("calibration", "opencv_stereo_9x6")
    return lambda side: sorted(glob.glob(str(data / f"{side}*.jpg")))


def _render_board(path, angle, shift):
    """A 9x6-inner-corner board (30 px squares) turned in the image plane and shifted: all
    such boards are parallel to the sensor."""
    board = np.full((7 * 30 + 60, 10 * 30 + 60), 255, np.uint8)
    for i in range(7):
        for j in range(10):
            if (i + j) % 2 == 0:
                board[30 + i * 30:60 + i * 30, 30 + j * 30:60 + j * 30] = 0
    m = cv2.getRotationMatrix2D((board.shape[1] / 2, board.shape[0] / 2), angle, 1.0)
    m[:, 2] += shift
    image = cv2.warpAffine(board, m, (640, 480), borderValue=255)
    cv2.imwrite(str(path), image)
    return str(path)


def test_mono_on_shared_set_writes_contract(tmp_path, shared_views):
    images = shared_views("left")
    out = tmp_path / "mono.json"
    argv = ["calibrate", "mono", *images, "--board", "9x6", "--square", "1.0", "--out", str(out)]
    assert _run(argv) == 0
    d = json.loads(out.read_text())
    assert {"rms", "K", "dist", "image_size", "views", "covariance"} <= set(d)
    assert d["image_size"] == [640, 480] and len(d["views"]) == 13 and len(d["dist"]) == 5
    assert 0.40 < d["rms"] < 0.42 and 530 < d["K"][0][0] < 542
    assert np.array(d["covariance"]["matrix"]).shape == (9, 9)


def test_stereo_on_shared_set_writes_contract_yaml_and_plot(tmp_path, capsys, shared_views):
    left, right = shared_views("left"), shared_views("right")
    out, plot, yml = tmp_path / "stereo.json", tmp_path / "views.png", tmp_path / "stereo.yml"
    argv = ["calibrate", "stereo", "--left", *left, "--right", *right, "--board", "9x6",
            "--square", "1.0", "--out", str(out), "--plot", str(plot), "--yaml", str(yml)]
    assert _run(argv) == 0
    d = json.loads(out.read_text())
    assert {"rms", "left", "right", "R", "T"} <= set(d)
    for side in ("left", "right"):
        assert {"K", "dist", "rms"} <= set(d[side])
    assert 0.43 < d["rms"] < 0.46 and -3.4 < d["T"][0] < -3.3
    assert cv2.imread(str(plot)) is not None
    printed = capsys.readouterr().out
    assert "stereo (pairs with the board in both images): 13 of 13 views used" in printed
    fs = cv2.FileStorage(str(yml), cv2.FILE_STORAGE_READ)
    np.testing.assert_allclose(fs.getNode("K1").mat(), d["left"]["K"], rtol=1e-12)
    np.testing.assert_allclose(fs.getNode("T").mat().ravel(), d["T"], rtol=1e-12)
    np.testing.assert_allclose(fs.getNode("R").mat(), d["R"], rtol=1e-12)
    assert fs.getNode("D2").mat().shape == (1, 5) and fs.getNode("image_width").real() == 640
    assert fs.getNode("P2").mat().shape == (3, 4)
    fs.release()


def test_no_images(tmp_path):
    with pytest.raises(ValueError, match="no images"):
        _run(["calibrate", "mono", "--out", str(tmp_path / "x.json")])
    with pytest.raises(ValueError, match="--left and --right"):
        _run(["calibrate", "stereo", "--left", "a.png", "--out", str(tmp_path / "x.json")])


def test_unreadable_and_missing_files(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not an image")
    with pytest.raises(ValueError, match="notes.txt: cv2 cannot read"):
        _run(["calibrate", "mono", str(text), "--out", str(tmp_path / "x.json")])
    with pytest.raises(ValueError, match="missing.png: no such image file"):
        _run(["calibrate", "mono", str(tmp_path / "missing.png"),
              "--out", str(tmp_path / "x.json")])
    with pytest.raises(ValueError, match="--board"):
        _run(["calibrate", "mono", str(text), "--board", "9by6", "--out", str(tmp_path / "x.json")])


def test_fewer_than_three_detections_name_the_failed_images(tmp_path):
    blank = []
    for i in range(3):
        path = tmp_path / f"blank{i}.png"
        cv2.imwrite(str(path), np.full((480, 640), 128, np.uint8))
        blank.append(str(path))
    good = [_render_board(tmp_path / "board.png", 0.0, (100, 50))]
    with pytest.raises(ValueError,
                       match=r"found in 1 view.*blank0.png, .*blank1.png, .*blank2.png"):
        _run(["calibrate", "mono", *good, *blank, "--out", str(tmp_path / "x.json")])


def test_mismatched_left_right_lists(tmp_path):
    with pytest.raises(ValueError, match="--left has 2 images but --right has 1"):
        _run(["calibrate", "stereo", "--left", "a.png", "b.png", "--right", "c.png",
              "--out", str(tmp_path / "x.json")])


def test_degenerate_parallel_boards_are_reported(tmp_path):
    rng = np.random.default_rng(0)
    images = [_render_board(tmp_path / f"b{i:02d}.png", rng.uniform(-20, 20),
                            rng.uniform([20, 20], [260, 180]))
              for i in range(13)]
    with pytest.raises(ValueError, match="degenerate views.*parallel"):
        _run(["calibrate", "mono", *images, "--out", str(tmp_path / "x.json")])


def _user_error(ran, *needles):
    assert ran.status == 2 and "Traceback" not in ran.err, ran.err
    line, = ran.err.strip().splitlines()
    assert re.match(r"jvtrack calibrate (mono|stereo): error: ", line), line  # names the subcommand
    for needle in needles:
        assert needle in line, (needle, line)


def test_outputs_are_checked_before_the_images(tmp_path, run_cli):
    missing = str(tmp_path / "missing.png")  # would be the error if the images came first
    (tmp_path / "dir.json").mkdir()
    _user_error(run_cli("calibrate", "mono", missing, "--out", tmp_path / "dir.json"),
                "--out", "is a folder")
    stereo = ["calibrate", "stereo", "--left", missing, "--right", missing]
    _user_error(run_cli(*stereo, "--out", tmp_path / "dir.json"), "--out", "is a folder")
    _user_error(run_cli(*stereo, "--out", tmp_path / "s.json", "--plot", tmp_path / "e.txt"),
                "--plot", "e.txt", "unsupported file type ('.txt')", ".png")
    _user_error(run_cli(*stereo, "--out", tmp_path / "s.json", "--yaml", tmp_path / "s.txt"),
                "--yaml", "unsupported file type ('.txt')", ".yml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.json"]


def test_rejected_views_are_counted_named_and_warned_about(tmp_path, run_cli, bars_at_once,
                                                          shared_views):
    images = shared_views("left")[:3]
    for i in range(4):
        path = tmp_path / f"blank{i}.png"
        cv2.imwrite(str(path), np.full((480, 640), 128, np.uint8))
        images.append(str(path))
    out = tmp_path / "sub" / "mono.json"
    ran = run_cli("calibrate", "mono", *images, "--out", out)
    assert ran.status == 0, ran.err
    assert "mono: 3 of 7 views used; rejected 4, the 9x6 board not found in: blank0.png, " \
           "blank1.png, blank2.png, blank3.png" in ran.out
    assert ("jvtrack calibrate mono: warning: the 9x6 board was not found in 4 of 7 views; "
            "check --board") in ran.err
    assert re.search(r"finding the 9x6 board: 100%.*7/7 .*image", ran.err)
    assert len(json.loads(out.read_text())["failed"]) == 4


def test_most_views_found_no_warning(tmp_path, run_cli, shared_views):
    images = shared_views("left")[:4]
    ran = run_cli("calibrate", "mono", *images, "--out", tmp_path / "mono.json")
    assert ran.status == 0, ran.err
    assert "mono: 4 of 4 views used\n" in ran.out and "warning" not in ran.err


def test_stereo_plot_names_views_by_file():
    fig = cli.calibrate.views_figure(["left01\nright01", "left02\nright02"],
                                     [[0.4, 0.5], [0.3, 0.6]], 0.45)
    labels = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert labels == ["left01\nright01", "left02\nright02"]


def test_stereo_same_images_for_both_cameras_is_refused(tmp_path, run_cli, shared_views):
    left = shared_views("left")
    out = tmp_path / "stereo.json"
    ran = run_cli("calibrate", "stereo", "--left", *left, "--right", *left, "--out", out)
    _user_error(ran, "the left and right images are the same in 13 of 13 pairs",
                "left01.jpg / left01.jpg")
    assert not out.exists() and "baseline" not in ran.out


def test_stereo_board_size_that_loses_a_view_is_warned_about(tmp_path, run_cli, shared_views):
    """--board 8x6 on the 9x6 board: cv2 finds an 8x6 part of it in most images but not in
    left01.jpg; that one rejected view is the sign of the wrong size."""
    left, right = shared_views("left")[:4], shared_views("right")[:4]
    ran = run_cli("calibrate", "stereo", "--left", *left, "--right", *right, "--board", "8x6",
                  "--out", tmp_path / "stereo.json")
    assert ran.status == 0, ran.err
    assert ("stereo (pairs with the board in both images): 3 of 4 views used; rejected 1, the "
            "8x6 board not found in: left01.jpg") in ran.out
    assert "warning: the 8x6 board was not found in 1 of 4 views; check --board" in ran.err
