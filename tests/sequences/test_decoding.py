"""Sequence I/O, decoding: frames decoded ahead in threads, in order, RGB, aligned; unreadable
and resized frames."""
import cv2
import jax
import numpy as np
import pytest

from jvtrack.sequences import (
    Sequence,
    SequenceError,
    empty_frames,
    iter_frames,
    load_frames,
    load_sequence,
)


def test_iter_frames_in_order_rgb_and_prefetch(tmp_path, files):
    paths = files.write_images(tmp_path / "p", 9, suffix=".png")
    seq = load_sequence(tmp_path / "p", box=[1, 1, 3, 3])
    expected = [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB) for p in paths]
    for threads, prefetch in [(1, 1), (3, 2), (4, 32)]:
        got = list(iter_frames(seq, threads=threads, prefetch=prefetch))
        assert len(got) == 9
        for a, b in zip(got, expected):
            np.testing.assert_array_equal(a, b)
    stack = load_frames(seq, threads=2)
    assert stack.shape == (9, files.H, files.W, 3) and stack.dtype == np.uint8
    assert stack.ctypes.data % 64 == 0  # aligned: jax.device_put uses it in place
    np.testing.assert_array_equal(stack, np.stack(expected))
    with pytest.raises(ValueError, match="threads and prefetch must be >= 1"):
        iter_frames(seq, threads=0)
    # closing the generator early stops cleanly
    it = iter_frames(seq, prefetch=3)
    next(it)
    it.close()


def test_in_memory_frames(files):
    frames = np.zeros((3, files.H, files.W, 3), np.uint8)
    seq = Sequence("mem", (), None, np.full((3, 4), np.nan), frames)
    assert len(list(iter_frames(seq))) == 3 and load_frames(seq) is not None


def test_unreadable_first_and_later_image(tmp_path, files):
    folder = files.otb_folder(tmp_path, files.ROWS, 5)
    (folder / "img" / "0003.jpg").write_bytes(b"not a jpeg")
    seq = load_sequence(folder)  # only the first frame is decoded on load
    with pytest.raises(SequenceError, match=r"0003.jpg: cannot read image"):
        load_frames(seq)
    (folder / "img" / "0001.jpg").write_bytes(b"")
    with pytest.raises(SequenceError, match=r"0001.jpg: cannot read image"):
        load_sequence(folder)


def test_frame_size_change(tmp_path, files):
    folder = files.otb_folder(tmp_path, files.ROWS, 5)
    cv2.imwrite(str(folder / "img" / "0004.jpg"), np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(SequenceError, match=r"0004.jpg: frame size \(10, 10\) differs"):
        load_frames(load_sequence(folder))


def test_empty_frames_are_aligned_and_used_in_place():
    for shape in [(3, 5, 7, 3), (1, 1, 1, 3), (2, 37, 41, 3)]:
        frames = empty_frames(shape)
        assert frames.shape == shape and frames.dtype == np.uint8 and frames.flags.c_contiguous
        assert frames.ctypes.data % 64 == 0
        frames[...] = 9
        on_device = jax.device_put(frames, may_alias=True)
        assert on_device.unsafe_buffer_pointer() == frames.ctypes.data
        assert int(on_device.sum()) == 9 * frames.size
