"""`jvtrack track` on live sources: a camera that cannot be opened is one error line; a video file
read as a stream is tracked frame by frame in order, each box written as it comes and equal to
jvtrack.Tracker's on the same frames; a slow consumer of jvtrack.video.LiveFrames gets the newest
frame and the missed ones are counted; --show refuses where no window can be opened."""
import re
import time

import cv2
import numpy as np
import pytest

import jvtrack
from jvtrack import synthetic, video

FPS = 25


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A 30-frame 96x128 synthetic clip at 25 FPS, and its frames as decoded back."""
    seq = synthetic.make_sequence(num_frames=30, height=96, width=128, seed=5)
    path = tmp_path_factory.mktemp("live") / "clip.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), FPS, (128, 96))
    for frame in seq.frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    writer.release()
    cap = cv2.VideoCapture(str(path))
    decoded = []
    while (got := cap.read())[0]:
        decoded.append(cv2.cvtColor(got[1], cv2.COLOR_BGR2RGB))
    cap.release()
    return path, np.stack(decoded), seq.boxes[0]


def _one_line_error(ran, *needles):
    assert ran.status == 2 and "Traceback" not in ran.err, (ran.out, ran.err)
    lines = ran.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jvtrack track: error: "), ran.err
    assert all(n in lines[0] for n in needles), lines[0]


def test_a_camera_that_cannot_be_opened(tmp_path, run_cli):
    _one_line_error(run_cli("track", "9", "--box", "1,1,10,10", "--out", tmp_path),
                    "camera 9", "cannot open")
    assert not any(tmp_path.iterdir())
    with pytest.raises(OSError, match="camera 9: cannot open"):
        video.LiveFrames(9)


def test_a_video_file_read_as_a_stream(clip, tmp_path, run_cli):
    path, frames, box = clip
    ran = run_cli("track", path, "--live", "--box-format", "zero", "--box",
                  ",".join(str(float(v)) for v in box), "--out", tmp_path)
    assert ran.status == 0, ran.err
    lines = (tmp_path / "clip_color.txt").read_text().splitlines()
    assert lines[0].startswith("# frame,x,y,w,h,score,lost")
    rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    index = rows[:, 0].astype(int)
    assert index[0] == 0 and np.all(np.diff(index) > 0)
    tracked, read, dropped = (int(v) for v in re.search(
        r"tracked (\d+) of (\d+) frames read \((\d+) dropped", ran.out).groups())
    assert (tracked, read) == (len(rows), len(frames)) and tracked + dropped == read
    # the frames tracked, in order, by one Tracker: the same boxes and scores
    tracker = jvtrack.Tracker(method="color")
    tracker.init(frames[0], box)
    expected = [np.r_[tracker.box, tracker.score]]
    for i in index[1:]:
        tracker.update(frames[i])
        expected.append(np.r_[tracker.box, tracker.score])
    np.testing.assert_allclose(rows[:, 1:6], np.stack(expected), rtol=0, atol=5e-5 + 1e-6)


def test_a_slow_consumer_gets_the_newest_frame(clip):
    path, frames, _ = clip
    seen = []
    with video.LiveFrames(str(path)) as live:
        assert live.fps == pytest.approx(FPS)
        np.testing.assert_array_equal(live.first[1], frames[0])
        for index, frame in live:  # 4 frames' time per frame claimed
            np.testing.assert_array_equal(frame, frames[index])
            seen.append(index)
            time.sleep(4 / FPS)
    assert np.all(np.diff(seen) > 0) and live.read_count == len(frames)
    assert live.dropped > 0 and 1 + len(seen) + live.dropped == len(frames)


def test_show_needs_a_live_source_and_a_display(clip, tmp_path, run_cli, monkeypatch):
    path, _, box = clip
    args = ("--box-format", "zero", "--box", ",".join(str(float(v)) for v in box), "--out",
            tmp_path)
    _one_line_error(run_cli("track", path, "--show", *args), "--show", "--live")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    _one_line_error(run_cli("track", path, "--live", "--show", *args), "--show", "display")
    assert not any(tmp_path.iterdir())
