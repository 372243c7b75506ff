"""Sequence I/O, first boxes from a file or a user: finite, positive size, overlapping the first
frame."""
import numpy as np
import pytest

from jvtrack.sequences import SequenceError, load_sequence


@pytest.mark.parametrize("first, match", [("3,5,0,6", "positive width and height"),
                                          ("3,5,8,-2", "positive width and height"),
                                          ("NaN,5,8,6", "positive width and height"),
                                          ("40,5,8,6", "does not overlap the first frame"),  # x 39
                                          ("-20,5,8,6", "does not overlap the first frame"),
                                          ("3,30,8,6", "does not overlap the first frame")])
def test_bad_first_box(tmp_path, first, match, files):
    with pytest.raises(SequenceError, match=rf"groundtruth_rect.txt: first box .*{match}"):
        load_sequence(files.otb_folder(tmp_path, [first] + files.ROWS[1:], 5))


@pytest.mark.parametrize("box, match", [([1, 2, 3], "4 finite numbers"),
                                        ("1,2,x,4", "4 numbers"),
                                        ([1, 2, 0, 4], "positive width"),
                                        ([1, np.nan, 3, 4], "finite"),
                                        (["a", 1, 2, 3], "4 numbers"),
                                        ([100, 2, 3, 4], "does not overlap")])
def test_bad_user_box(tmp_path, box, match, files):
    files.write_images(tmp_path / "plain", 2)
    with pytest.raises(SequenceError, match=match):
        load_sequence(tmp_path / "plain", box=box)
