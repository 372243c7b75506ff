"""Sequence I/O: OTB/UAV123, VOT, plain folders and videos; every bad-input case; the six shared
sequences (skipped without ../shared)."""
from pathlib import Path

import cv2
import jax
import numpy as np
import pytest

from jvtrack.sequences import (
    Sequence,
    SequenceError,
    empty_frames,
    find_sequences,
    iter_frames,
    load_frames,
    load_sequence,
    read_groundtruth,
    write_boxes,
)

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "tracking"
H, W = 24, 32


def frame(i: int) -> np.ndarray:
    """(H, W, 3) uint8 BGR test frame, different per index (a bright square moving right)."""
    img = np.full((H, W, 3), 40, np.uint8)
    img[4:12, 2 + i : 10 + i] = (30, 60, 220)  # BGR: red-ish square
    return img


def write_images(folder: Path, n: int, *, digits: int = 4, start: int = 1, suffix: str = ".jpg") -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n):
        p = folder / f"{start + i:0{digits}d}{suffix}"
        assert cv2.imwrite(str(p), frame(i))
        paths.append(p)
    return paths


def otb_folder(root: Path, rows: list[str], n_images: int, name: str = "seq") -> Path:
    folder = root / name
    write_images(folder / "img", n_images)
    (folder / "groundtruth_rect.txt").write_text("\n".join(rows) + "\n")
    return folder


ROWS = ["3,5,8,6", "4\t5\t8\t6", "5 5 8 6", "6,  5, 8,6", "7,5,8,6"]


# ---------------------------------------------------------------- layouts


def test_otb_one_based_and_mixed_delimiters(tmp_path):
    seq = load_sequence(otb_folder(tmp_path, ROWS, 5))
    assert seq.name == "seq" and seq.video_path is None and seq.frames is None
    assert len(seq.frame_paths) == 5 and seq.frame_paths[0].endswith("img/0001.jpg")
    assert seq.boxes.dtype == np.float64 and seq.boxes.shape == (5, 4)
    np.testing.assert_array_equal(seq.boxes[:, 0], [2, 3, 4, 5, 6])  # 1-based -> 0-based
    np.testing.assert_array_equal(seq.boxes[:, 1], 4)
    np.testing.assert_array_equal(seq.boxes[:, 2:], [[8, 6]] * 5)


def test_vot_polygons_zero_based(tmp_path):
    folder = tmp_path / "vot"
    write_images(folder / "imgs", 3, digits=8)
    (folder / "groundtruth.txt").write_text(
        "10.5,4,20,6,18,14,8.5,12\n"  # rotated quadrilateral: x 8.5..20, y 4..14
        "3,4,10,8\n"  # 4 values: x, y, w, h
        "1,1,2,1,2,2,1,2\n"
    )
    seq = load_sequence(folder)
    np.testing.assert_allclose(seq.boxes, [[8.5, 4, 11.5, 10], [3, 4, 10, 8], [1, 1, 1, 1]])
    assert seq.frame_paths[0].endswith("imgs/00000001.jpg")


def test_vot_images_in_the_folder_itself_and_frames_txt(tmp_path):
    folder = tmp_path / "bag"
    write_images(folder, 6, digits=8)
    (folder / "groundtruth.txt").write_text("\n".join(["1,1,5,5"] * 4) + "\n")
    (folder / "bag_frames.txt").write_text("2,5\n")
    seq = load_sequence(folder)
    assert [Path(p).name for p in seq.frame_paths] == [f"{i:08d}.jpg" for i in range(2, 6)]


def test_cfg_json_range_like_football1(tmp_path):
    folder = otb_folder(tmp_path, ["3,5,8,6"] * 4, 6)
    (folder / "cfg.json").write_text('{"startFrame": 1, "endFrame": 4, "name": "x"}')
    seq = load_sequence(folder)
    assert seq.num_frames == 4 and seq.frame_paths[-1].endswith("0004.jpg")


def test_cfg_json_range_by_file_number(tmp_path):
    """OTB's David: images 0300.. with startFrame 300."""
    folder = tmp_path / "david"
    write_images(folder / "img", 4, start=300)
    (folder / "groundtruth_rect.txt").write_text("3,5,8,6\n" * 3)
    (folder / "cfg.json").write_text('{"startFrame": 301, "endFrame": 303}')
    seq = load_sequence(folder)
    assert [Path(p).name for p in seq.frame_paths] == ["0301.jpg", "0302.jpg", "0303.jpg"]


def test_later_invalid_rows_become_nan(tmp_path):
    rows = ["3,5,8,6", "NaN,NaN,NaN,NaN", "4,5,0,6", "4,5,8,-1", "4,5,8,6"]
    seq = load_sequence(otb_folder(tmp_path, rows, 5))
    assert np.isnan(seq.boxes[1:4]).all() and np.isfinite(seq.boxes[[0, 4]]).all()


def test_plain_folder_with_box(tmp_path):
    write_images(tmp_path / "plain", 4, suffix=".png")
    seq = load_sequence(tmp_path / "plain", box=[1, 2, 5, 6])
    np.testing.assert_array_equal(seq.boxes[0], [1, 2, 5, 6])
    assert seq.boxes.shape == (4, 4) and np.isnan(seq.boxes[1:]).all()
    seq = load_sequence(tmp_path / "plain", box="1, 2,5\t6")
    np.testing.assert_array_equal(seq.boxes[0], [1, 2, 5, 6])


def test_box_replaces_ground_truth(tmp_path):
    seq = load_sequence(otb_folder(tmp_path, ROWS, 5), box=(0, 0, 4, 4))
    np.testing.assert_array_equal(seq.boxes[0], [0, 0, 4, 4])
    assert np.isnan(seq.boxes[1:]).all() and len(seq.frame_paths) == 5


def write_video(path: Path, n: int) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10, (W, H))
    assert writer.isOpened()
    for i in range(n):
        writer.write(frame(i))
    writer.release()
    return path


def test_video_with_box(tmp_path):
    video = write_video(tmp_path / "clip.mp4", 7)
    seq = load_sequence(video, box=[2, 4, 8, 8])
    assert seq.video_path == str(video) and seq.frame_paths == () and seq.num_frames == 7
    frames = list(iter_frames(seq, prefetch=2))
    assert len(frames) == 7 and frames[0].shape == (H, W, 3) and frames[0].dtype == np.uint8
    assert load_frames(seq).shape == (7, H, W, 3)
    # RGB: the square is red (BGR (30, 60, 220) written)
    r, g, b = frames[0][8, 5].astype(int)
    assert r > 150 and b < 100


# ---------------------------------------------------------------- frames


def test_iter_frames_in_order_rgb_and_prefetch(tmp_path):
    paths = write_images(tmp_path / "p", 9, suffix=".png")
    seq = load_sequence(tmp_path / "p", box=[1, 1, 3, 3])
    expected = [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB) for p in paths]
    for threads, prefetch in [(1, 1), (3, 2), (4, 32)]:
        got = list(iter_frames(seq, threads=threads, prefetch=prefetch))
        assert len(got) == 9
        for a, b in zip(got, expected):
            np.testing.assert_array_equal(a, b)
    stack = load_frames(seq, threads=2)
    assert stack.shape == (9, H, W, 3) and stack.dtype == np.uint8
    assert stack.ctypes.data % 64 == 0  # aligned: jax.device_put uses it in place
    np.testing.assert_array_equal(stack, np.stack(expected))
    with pytest.raises(ValueError, match="threads and prefetch must be >= 1"):
        iter_frames(seq, threads=0)
    # closing the generator early stops cleanly
    it = iter_frames(seq, prefetch=3)
    next(it)
    it.close()


def test_in_memory_frames():
    frames = np.zeros((3, H, W, 3), np.uint8)
    seq = Sequence("mem", (), None, np.full((3, 4), np.nan), frames)
    assert len(list(iter_frames(seq))) == 3 and load_frames(seq) is not None


def test_write_boxes_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    boxes = np.column_stack([rng.uniform(-5, 300, (20, 2)), rng.uniform(1, 80, (20, 2))]).astype(np.float32)
    boxes[:3] = np.round(boxes[:3])
    boxes[7] = np.nan
    path = tmp_path / "out" / "boxes.txt"
    write_boxes(path, boxes)
    first = path.read_text().splitlines()[0].split(",")
    assert first[0] == str(int(boxes[0, 0]) + 1)  # whole numbers without ".0", 1-based
    back = read_groundtruth(path, one_based=True)
    np.testing.assert_array_equal(back, boxes.astype(np.float64))  # exact, NaN row included
    # and a folder with it loads back the same boxes
    folder = tmp_path / "seq"
    write_images(folder / "img", 20, suffix=".png")
    boxes[0] = [1, 1, 5, 5]
    write_boxes(folder / "groundtruth_rect.txt", boxes)
    np.testing.assert_array_equal(load_sequence(folder).boxes, boxes.astype(np.float64))
    with pytest.raises(ValueError, match=r"\(T, 4\)"):
        write_boxes(path, boxes[:, :3])


def test_find_sequences(tmp_path):
    otb_folder(tmp_path / "set", ROWS, 5, name="b")
    otb_folder(tmp_path / "set", ROWS, 5, name="a")
    (tmp_path / "set" / "notes").mkdir()
    seqs = find_sequences([tmp_path / "set"])
    assert [s.name for s in seqs] == ["a", "b"]
    assert [s.name for s in find_sequences(tmp_path / "set" / "b")] == ["b"]
    with pytest.raises(SequenceError, match="no sequence found"):
        find_sequences([tmp_path / "set" / "notes"])
    with pytest.raises(SequenceError, match="not a folder"):
        find_sequences([tmp_path / "missing"])


# ---------------------------------------------------------------- bad input


def test_missing_path(tmp_path):
    with pytest.raises(SequenceError, match="no such file or folder"):
        load_sequence(tmp_path / "nope")


def test_missing_ground_truth_needs_a_box(tmp_path):
    write_images(tmp_path / "plain", 2)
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


def test_empty_ground_truth(tmp_path):
    with pytest.raises(SequenceError, match="groundtruth_rect.txt: ground-truth file is empty"):
        load_sequence(otb_folder(tmp_path, ["", "  "], 2))


@pytest.mark.parametrize("row, match", [("1,2,3", "expected 4 or 8 values, got 3"),
                                        ("1,2,3,4,5,6", "expected 4 or 8 values, got 6"),
                                        ("1,2,x,4", "not numeric")])
def test_bad_rows_name_the_line(tmp_path, row, match):
    with pytest.raises(SequenceError, match=rf"groundtruth_rect.txt:2: {match}"):
        load_sequence(otb_folder(tmp_path, ["3,5,8,6", row, "3,5,8,6"], 3))


def test_count_mismatch_names_both_counts(tmp_path):
    with pytest.raises(SequenceError, match=r"groundtruth_rect.txt: 5 ground-truth rows but 4 images"):
        load_sequence(otb_folder(tmp_path, ROWS, 4))


def test_frame_range_errors(tmp_path):
    folder = otb_folder(tmp_path, ROWS, 6)
    (folder / "cfg.json").write_text('{"startFrame": 1, "endFrame": 4}')
    with pytest.raises(SequenceError, match=r"5 ground-truth rows but cfg.json gives 4 frames"):
        load_sequence(folder)
    (folder / "cfg.json").write_text('{"startFrame": 1, "endFrame": 9}')
    with pytest.raises(SequenceError, match=r"cfg.json: frames 1..9 requested but .* lacks frame 7"):
        load_sequence(folder)
    (folder / "cfg.json").write_text('{"endFrame": 9}')
    with pytest.raises(SequenceError, match=r"cfg.json: expected a JSON object with integer startFrame"):
        load_sequence(folder)


def test_unreadable_first_and_later_image(tmp_path):
    folder = otb_folder(tmp_path, ROWS, 5)
    (folder / "img" / "0003.jpg").write_bytes(b"not a jpeg")
    seq = load_sequence(folder)  # only the first frame is decoded on load
    with pytest.raises(SequenceError, match=r"0003.jpg: cannot read image"):
        load_frames(seq)
    (folder / "img" / "0001.jpg").write_bytes(b"")
    with pytest.raises(SequenceError, match=r"0001.jpg: cannot read image"):
        load_sequence(folder)


def test_frame_size_change(tmp_path):
    folder = otb_folder(tmp_path, ROWS, 5)
    cv2.imwrite(str(folder / "img" / "0004.jpg"), np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(SequenceError, match=r"0004.jpg: frame size \(10, 10\) differs"):
        load_frames(load_sequence(folder))


@pytest.mark.parametrize("first, match", [("3,5,0,6", "positive width and height"),
                                          ("3,5,8,-2", "positive width and height"),
                                          ("NaN,5,8,6", "positive width and height"),
                                          ("40,5,8,6", "does not overlap the first frame"),  # x = 39 >= W
                                          ("-20,5,8,6", "does not overlap the first frame"),
                                          ("3,30,8,6", "does not overlap the first frame")])
def test_bad_first_box(tmp_path, first, match):
    with pytest.raises(SequenceError, match=rf"groundtruth_rect.txt: first box .*{match}"):
        load_sequence(otb_folder(tmp_path, [first] + ROWS[1:], 5))


@pytest.mark.parametrize("box, match", [([1, 2, 3], "4 finite numbers"), ("1,2,x,4", "4 numbers"),
                                        ([1, 2, 0, 4], "positive width"), ([1, np.nan, 3, 4], "finite"),
                                        (["a", 1, 2, 3], "4 numbers"), ([100, 2, 3, 4], "does not overlap")])
def test_bad_user_box(tmp_path, box, match):
    write_images(tmp_path / "plain", 2)
    with pytest.raises(SequenceError, match=match):
        load_sequence(tmp_path / "plain", box=box)


def test_video_errors(tmp_path):
    video = write_video(tmp_path / "clip.mp4", 3)
    with pytest.raises(SequenceError, match="clip.mp4: a video needs a first box"):
        load_sequence(video)
    bad = tmp_path / "broken.mp4"
    bad.write_bytes(b"\x00" * 100)
    with pytest.raises(SequenceError, match="broken.mp4: cannot read video"):
        load_sequence(bad, box=[1, 1, 4, 4])
    with pytest.raises(SequenceError, match="does not overlap"):
        load_sequence(video, box=[-50, 1, 4, 4])


# ---------------------------------------------------------------- shared data


def test_shared_sequences():
    if not DATA.is_dir():
        pytest.skip(f"shared tracking data not found at {DATA} (../shared next to the repo)")
    seqs = find_sequences([DATA])
    counts = {s.name: s.num_frames for s in seqs}
    assert counts == {"Biker": 142, "Couple": 140, "Crossing": 120, "Football1": 74, "Girl": 500, "vot15_bag": 196}
    for s in seqs:
        assert len(s.frame_paths) == s.num_frames and np.isfinite(s.boxes).all()
    by_name = {s.name: s for s in seqs}
    np.testing.assert_array_equal(by_name["Couple"].boxes[0], [50, 46, 25, 62])  # file: 51 47 25 62 (tab)
    np.testing.assert_array_equal(by_name["Football1"].boxes[0], [152, 104, 26, 43])  # file: 153,105,26,43
    np.testing.assert_allclose(by_name["vot15_bag"].boxes[0],
                               [291.827, 124.711, 442.173 - 291.827, 264.289 - 124.711])
    assert Path(by_name["Football1"].frame_paths[-1]).name == "0074.jpg"
    first = next(iter_frames(by_name["Girl"]))
    assert first.shape == (96, 128, 3) and first.dtype == np.uint8


def test_binary_ground_truth(tmp_path):
    folder = otb_folder(tmp_path, ROWS, 5)
    (folder / "groundtruth_rect.txt").write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(SequenceError, match="groundtruth_rect.txt: ground-truth file is not text"):
        load_sequence(folder)


def test_empty_frames_are_aligned_and_used_in_place():
    for shape in [(3, 5, 7, 3), (1, 1, 1, 3), (2, 37, 41, 3)]:
        frames = empty_frames(shape)
        assert frames.shape == shape and frames.dtype == np.uint8 and frames.flags.c_contiguous
        assert frames.ctypes.data % 64 == 0
        frames[...] = 9
        on_device = jax.device_put(frames, may_alias=True)
        assert on_device.unsafe_buffer_pointer() == frames.ctypes.data
        assert int(on_device.sum()) == 9 * frames.size
