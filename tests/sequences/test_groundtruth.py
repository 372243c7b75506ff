"""Sequence I/O, ground-truth files: NaN rows, the OTB writer round trip, every malformed file
named with its line."""
import numpy as np
import pytest

from jvtrack.sequences import SequenceError, load_sequence, read_groundtruth, write_boxes


def test_later_invalid_rows_become_nan(tmp_path, files):
    rows = ["3,5,8,6", "NaN,NaN,NaN,NaN", "4,5,0,6", "4,5,8,-1", "4,5,8,6"]
    seq = load_sequence(files.otb_folder(tmp_path, rows, 5))
    assert np.isnan(seq.boxes[1:4]).all() and np.isfinite(seq.boxes[[0, 4]]).all()


def test_write_boxes_round_trip(tmp_path, files):
    rng = np.random.default_rng(0)
    boxes = np.column_stack([rng.uniform(-5, 300, (20, 2)), rng.uniform(1, 80, (20, 2))])
    boxes = boxes.astype(np.float32)
    boxes[:3] = np.round(boxes[:3])
    boxes[7] = np.nan
    path = tmp_path / "out" / "boxes.txt"
    write_boxes(path, boxes)
    header, first = path.read_text().splitlines()[:2]
    assert header.startswith("#") and "1-based" in header  # the file says its convention
    assert first.split(",")[0] == str(int(boxes[0, 0]) + 1)  # whole numbers without ".0"
    back = read_groundtruth(path, one_based=True)
    np.testing.assert_array_equal(back, boxes.astype(np.float64))  # exact, NaN row included
    # and a folder with it loads back the same boxes
    folder = tmp_path / "seq"
    files.write_images(folder / "img", 20, suffix=".png")
    boxes[0] = [1, 1, 5, 5]
    write_boxes(folder / "groundtruth_rect.txt", boxes)
    np.testing.assert_array_equal(load_sequence(folder).boxes, boxes.astype(np.float64))
    with pytest.raises(ValueError, match=r"\(T, 4\)"):
        write_boxes(path, boxes[:, :3])


def test_empty_ground_truth(tmp_path, files):
    with pytest.raises(SequenceError, match="groundtruth_rect.txt: ground-truth file is empty"):
        load_sequence(files.otb_folder(tmp_path, ["", "  "], 2))


@pytest.mark.parametrize("row, match", [("1,2,3", "expected 4 or 8 values, got 3"),
                                        ("1,2,3,4,5,6", "expected 4 or 8 values, got 6"),
                                        ("1,2,x,4", "not numeric")])
def test_bad_rows_name_the_line(tmp_path, row, match, files):
    with pytest.raises(SequenceError, match=rf"groundtruth_rect.txt:2: {match}"):
        load_sequence(files.otb_folder(tmp_path, ["3,5,8,6", row, "3,5,8,6"], 3))


def test_binary_ground_truth(tmp_path, files):
    folder = files.otb_folder(tmp_path, files.ROWS, 5)
    (folder / "groundtruth_rect.txt").write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(SequenceError, match="groundtruth_rect.txt: ground-truth file is not text"):
        load_sequence(folder)


def test_written_convention_is_stated_and_honoured(tmp_path):
    boxes = np.array([[0, 0, 4, 5], [2.5, -1, 3, 3]], np.float32)
    zero, otb = tmp_path / "zero.txt", tmp_path / "otb.txt"
    write_boxes(zero, boxes, one_based=False)
    write_boxes(otb, boxes)
    assert zero.read_text().splitlines() == ["# x,y,w,h px, 0-based (the top-left pixel is 0,0)",
                                             "0,0,4,5", "2.5,-1,3,3"]
    assert otb.read_text().splitlines()[1:] == ["1,1,4,5", "3.5,0,3,3"]
    # the header decides, whatever the caller's default for a file without one
    for path in (zero, otb):
        for one_based in (True, False):
            np.testing.assert_array_equal(read_groundtruth(path, one_based=one_based), boxes)
    # numpy reads the rows past the header (a comment), in the file's own convention
    np.testing.assert_array_equal(np.loadtxt(zero, delimiter=","), boxes)
    np.testing.assert_array_equal(np.loadtxt(otb, delimiter=",")[:, :2] - 1, boxes[:, :2])


def test_comments_and_files_without_a_header(tmp_path):
    path = tmp_path / "gt.txt"
    path.write_text("# any comment\n3,5,8,6\n# 0-based, but after the first row: a comment\n"
                    "4,5,8,6\n")
    np.testing.assert_array_equal(read_groundtruth(path, one_based=True),
                                  [[2, 4, 8, 6], [3, 4, 8, 6]])
    np.testing.assert_array_equal(read_groundtruth(path, one_based=False),
                                  [[3, 5, 8, 6], [4, 5, 8, 6]])


def test_a_first_row_without_a_box_is_an_error(tmp_path, files):
    """A tracker starts from frame 1's box, so a ground truth whose first row is NaN (target
    absent) is refused on load, naming the file; later NaN rows load as NaN."""
    rows = ["NaN,NaN,NaN,NaN"] + files.ROWS[1:]
    with pytest.raises(SequenceError, match=r"groundtruth_rect.txt: first box \[nan"):
        load_sequence(files.otb_folder(tmp_path, rows, 5))
