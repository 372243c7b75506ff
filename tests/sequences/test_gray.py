"""Gray versions of sequences: the frames are cv2's RGB -> gray -> RGB, the ground truth and the
frame source are the original's, and every way of decoding them applies it."""
import cv2
import numpy as np
import pytest

from jvtrack.sequences import (
    GRAY_SUFFIX,
    Sequence,
    gray_frame,
    gray_version,
    iter_frames,
    load_frames,
    load_sequence,
    original_name,
)


def _colors():
    rng = np.random.default_rng(3)
    return rng.integers(0, 256, (4, 6, 3), dtype=np.uint8)


def test_gray_frame_is_cv2_gray_in_three_channels():
    frame = _colors()
    gray = gray_frame(frame)
    assert gray.shape == frame.shape and gray.dtype == np.uint8
    expected = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
    for c in range(3):
        np.testing.assert_array_equal(gray[..., c], expected)
    # OpenCV's luma, Y = 0.299 R + 0.587 G + 0.114 B, to the nearest integer
    luma = frame.astype(np.float64) @ [0.299, 0.587, 0.114]
    assert np.abs(gray[..., 0] - luma).max() <= 0.5 + 1e-6


def test_gray_frame_reads_the_frame_as_rgb():
    red = np.zeros((2, 2, 3), np.uint8)
    red[..., 0] = 255  # pure red in RGB: Y = 0.299 * 255 = 76; read as BGR (blue) it would be 29
    np.testing.assert_array_equal(gray_frame(red), 76)


def test_gray_frame_bad_input():
    with pytest.raises(ValueError, match=r"\(H, W, 3\) uint8 RGB"):
        gray_frame(np.zeros((2, 2), np.uint8))
    with pytest.raises(ValueError, match=r"\(H, W, 3\) uint8 RGB"):
        gray_frame(np.zeros((2, 2, 3), np.float32))


def test_gray_version_of_a_folder(tmp_path, files):
    seq = load_sequence(files.otb_folder(tmp_path, files.ROWS, 5))
    gray = gray_version(seq)
    assert gray.name == "seq:gray" == seq.name + GRAY_SUFFIX and original_name(gray.name) == "seq"
    assert gray.gray and not seq.gray and gray.frame_paths == seq.frame_paths
    np.testing.assert_array_equal(gray.boxes, seq.boxes)
    color = load_frames(seq)
    expected = np.stack([gray_frame(f) for f in color])
    assert (color[..., 0] != color[..., 2]).any()  # the test frames have color to lose
    np.testing.assert_array_equal(load_frames(gray), expected)
    np.testing.assert_array_equal(np.stack(list(iter_frames(gray, threads=2))), expected)
    with pytest.raises(ValueError, match="already a gray version"):
        gray_version(gray)


def test_gray_version_in_memory():
    frames = np.stack([_colors()] * 3)
    seq = Sequence("mem", (), None, np.zeros((3, 4)), frames)
    gray = load_frames(gray_version(seq))
    np.testing.assert_array_equal(gray, np.stack([gray_frame(f) for f in frames]))
    np.testing.assert_array_equal(load_frames(seq), frames)  # the original keeps its colors
    assert original_name("Girl") == "Girl"
