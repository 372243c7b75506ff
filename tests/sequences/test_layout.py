"""Sequence I/O, layouts: OTB / UAV123, VOT, plain folders and videos; frame ranges;
find_sequences; the six shared sequences (skipped without the shared data)."""
from pathlib import Path

import numpy as np
import pytest

from jvtrack.sequences import SequenceError, find_sequences, iter_frames, load_frames, load_sequence


def test_otb_one_based_and_mixed_delimiters(tmp_path, files):
    seq = load_sequence(files.otb_folder(tmp_path, files.ROWS, 5))
    assert seq.name == "seq" and seq.video_path is None and seq.frames is None
    assert len(seq.frame_paths) == 5 and seq.frame_paths[0].endswith("img/0001.jpg")
    assert seq.boxes.dtype == np.float64 and seq.boxes.shape == (5, 4)
    np.testing.assert_array_equal(seq.boxes[:, 0], [2, 3, 4, 5, 6])  # 1-based -> 0-based
    np.testing.assert_array_equal(seq.boxes[:, 1], 4)
    np.testing.assert_array_equal(seq.boxes[:, 2:], [[8, 6]] * 5)


def test_vot_polygons_zero_based(tmp_path, files):
    folder = tmp_path / "vot"
    files.write_images(folder / "imgs", 3, digits=8)
    (folder / "groundtruth.txt").write_text(
        "10.5,4,20,6,18,14,8.5,12\n"  # rotated quadrilateral: x 8.5..20, y 4..14
        "3,4,10,8\n"  # 4 values: x, y, w, h
        "1,1,2,1,2,2,1,2\n"
    )
    seq = load_sequence(folder)
    np.testing.assert_allclose(seq.boxes, [[8.5, 4, 11.5, 10], [3, 4, 10, 8], [1, 1, 1, 1]])
    assert seq.frame_paths[0].endswith("imgs/00000001.jpg")


def test_vot_images_in_the_folder_itself_and_frames_txt(tmp_path, files):
    folder = tmp_path / "bag"
    files.write_images(folder, 6, digits=8)
    (folder / "groundtruth.txt").write_text("\n".join(["1,1,5,5"] * 4) + "\n")
    (folder / "bag_frames.txt").write_text("2,5\n")
    seq = load_sequence(folder)
    assert [Path(p).name for p in seq.frame_paths] == [f"{i:08d}.jpg" for i in range(2, 6)]


def test_cfg_json_range_like_football1(tmp_path, files):
    folder = files.otb_folder(tmp_path, ["3,5,8,6"] * 4, 6)
    (folder / "cfg.json").write_text('{"startFrame": 1, "endFrame": 4, "name": "x"}')
    seq = load_sequence(folder)
    assert seq.num_frames == 4 and seq.frame_paths[-1].endswith("0004.jpg")


def test_cfg_json_range_by_file_number(tmp_path, files):
    """OTB's David: images 0300.. with startFrame 300."""
    folder = tmp_path / "david"
    files.write_images(folder / "img", 4, start=300)
    (folder / "groundtruth_rect.txt").write_text("3,5,8,6\n" * 3)
    (folder / "cfg.json").write_text('{"startFrame": 301, "endFrame": 303}')
    seq = load_sequence(folder)
    assert [Path(p).name for p in seq.frame_paths] == ["0301.jpg", "0302.jpg", "0303.jpg"]


def test_plain_folder_with_box(tmp_path, files):
    files.write_images(tmp_path / "plain", 4, suffix=".png")
    seq = load_sequence(tmp_path / "plain", box=[1, 2, 5, 6])
    np.testing.assert_array_equal(seq.boxes[0], [1, 2, 5, 6])
    assert seq.boxes.shape == (4, 4) and np.isnan(seq.boxes[1:]).all()
    seq = load_sequence(tmp_path / "plain", box="1, 2,5\t6")
    np.testing.assert_array_equal(seq.boxes[0], [1, 2, 5, 6])


def test_box_replaces_ground_truth(tmp_path, files):
    seq = load_sequence(files.otb_folder(tmp_path, files.ROWS, 5), box=(0, 0, 4, 4))
    np.testing.assert_array_equal(seq.boxes[0], [0, 0, 4, 4])
    assert np.isnan(seq.boxes[1:]).all() and len(seq.frame_paths) == 5


def test_video_with_box(tmp_path, files):
    video = files.write_video(tmp_path / "clip.mp4", 7)
    seq = load_sequence(video, box=[2, 4, 8, 8])
    assert seq.video_path == str(video) and seq.frame_paths == () and seq.num_frames == 7
    frames = list(iter_frames(seq, prefetch=2))
    assert len(frames) == 7 and frames[0].shape == (files.H, files.W, 3)
    assert frames[0].dtype == np.uint8
    assert load_frames(seq).shape == (7, files.H, files.W, 3)
    # RGB: the square is red (BGR (30, 60, 220) written)
    r, g, b = frames[0][8, 5].astype(int)
    assert r > 150 and b < 100


def test_find_sequences(tmp_path, files):
    files.otb_folder(tmp_path / "set", files.ROWS, 5, name="b")
    files.otb_folder(tmp_path / "set", files.ROWS, 5, name="a")
    (tmp_path / "set" / "notes").mkdir()
    seqs = find_sequences([tmp_path / "set"])
    assert [s.name for s in seqs] == ["a", "b"]
    assert [s.name for s in find_sequences(tmp_path / "set" / "b")] == ["b"]
    with pytest.raises(SequenceError, match="no sequence found"):
        find_sequences([tmp_path / "set" / "notes"])
    with pytest.raises(SequenceError, match="not a folder"):
        find_sequences([tmp_path / "missing"])
    assert [s.name for s in find_sequences(tmp_path / "set", names=["b"])] == ["b"]
    with pytest.raises(SequenceError, match="no sequence named c, d"):
        find_sequences(tmp_path / "set", names=["a", "d", "c"])


def test_missing_path(tmp_path):
    with pytest.raises(SequenceError, match="no such file or folder"):
        load_sequence(tmp_path / "nope")


def test_missing_ground_truth_needs_a_box(tmp_path, files):
    files.write_images(tmp_path / "plain", 2)
    with pytest.raises(SequenceError, match="no ground truth.*needs a first box"):
        load_sequence(tmp_path / "plain")


def test_missing_image_folder(tmp_path):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "groundtruth_rect.txt").write_text("1,1,2,2\n")
    with pytest.raises(SequenceError, match="img: image folder not found"):
        load_sequence(tmp_path / "s")
    (tmp_path / "s" / "img").mkdir()
    with pytest.raises(SequenceError, match="img: no images"):
        load_sequence(tmp_path / "s")


def test_count_mismatch_names_both_counts(tmp_path, files):
    with pytest.raises(SequenceError,
                       match=r"groundtruth_rect.txt: 5 ground-truth rows but 4 images"):
        load_sequence(files.otb_folder(tmp_path, files.ROWS, 4))


def test_frame_range_errors(tmp_path, files):
    folder = files.otb_folder(tmp_path, files.ROWS, 6)
    (folder / "cfg.json").write_text('{"startFrame": 1, "endFrame": 4}')
    with pytest.raises(SequenceError, match=r"5 ground-truth rows but cfg.json gives 4 frames"):
        load_sequence(folder)
    (folder / "cfg.json").write_text('{"startFrame": 1, "endFrame": 9}')
    with pytest.raises(SequenceError,
                       match=r"cfg.json: frames 1..9 requested but .* lacks frame 7"):
        load_sequence(folder)
    (folder / "cfg.json").write_text('{"endFrame": 9}')
    with pytest.raises(SequenceError,
                       match=r"cfg.json: expected a JSON object with integer startFrame"):
        load_sequence(folder)


def test_video_errors(tmp_path, files):
    video = files.write_video(tmp_path / "clip.mp4", 3)
    with pytest.raises(SequenceError, match="clip.mp4: a video needs a first box"):
        load_sequence(video)
    bad = tmp_path / "broken.mp4"
    bad.write_bytes(b"\x00" * 100)
    with pytest.raises(SequenceError, match="broken.mp4: cannot read video"):
        load_sequence(bad, box=[1, 1, 4, 4])
    with pytest.raises(SequenceError, match="does not overlap"):
        load_sequence(video, box=[-50, 1, 4, 4])


def test_shared_sequences(shared_data):
    seqs = find_sequences([shared_data("tracking")])
    counts = {s.name: s.num_frames for s in seqs}
    assert counts == {"Biker": 142, "Couple": 140, "Crossing": 120, "Football1": 74, "Girl": 500,
                      "vot15_bag": 196}
    for s in seqs:
        assert len(s.frame_paths) == s.num_frames and np.isfinite(s.boxes).all()
    by_name = {s.name: s for s in seqs}
    np.testing.assert_array_equal(by_name["Couple"].boxes[0], [50, 46, 25, 62])  # file: 51 47 25 62
    # file: 153,105,26,43
    np.testing.assert_array_equal(by_name["Football1"].boxes[0], [152, 104, 26, 43])
    np.testing.assert_allclose(by_name["vot15_bag"].boxes[0],
                               [291.827, 124.711, 442.173 - 291.827, 264.289 - 124.711])
    assert Path(by_name["Football1"].frame_paths[-1]).name == "0074.jpg"
    first = next(iter_frames(by_name["Girl"]))
    assert first.shape == (96, 128, 3) and first.dtype == np.uint8


def test_shared_train_sequences_with_absent_targets(shared_data):
    """The train README's 132 NaN rows (target absent) load as NaN rows, the first box valid."""
    seqs = find_sequences([shared_data("train")])
    absent = {s.name: int(np.isnan(s.boxes).all(axis=1).sum()) for s in seqs}
    assert {n: k for n, k in absent.items() if k} == {
        "tld_pedestrian2": 72, "uav123_group3_2": 35, "uav123_car14": 25}
    for s in seqs:
        assert np.isfinite(s.boxes[0]).all()
        assert (np.isnan(s.boxes).all(axis=1) | np.isfinite(s.boxes).all(axis=1)).all()
