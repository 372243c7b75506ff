"""`jvtrack trax` driven by vot-trax's own TraX client, as the VOT toolkit drives a tracker: a
process on pipes, rectangle regions, image paths. Its boxes are jvtrack.track's; a bad first box
ends the session with a reason the client reads and one error line on stderr."""
import subprocess
import sys

import cv2
import numpy as np
import pytest

trax = pytest.importorskip("trax")
from trax.client import Client  # noqa: E402

import jvtrack  # noqa: E402
from jvtrack import synthetic  # noqa: E402

METHOD = "color"


@pytest.fixture(scope="module")
def frames_on_disk(tmp_path_factory):
    """A 20-frame 96x128 synthetic sequence as PNG files (lossless: the server reads back the
    very frames) and its ground truth."""
    seq = synthetic.make_sequence(num_frames=20, height=96, width=128, seed=4)
    folder = tmp_path_factory.mktemp("trax")
    paths = []
    for i, frame in enumerate(seq.frames):
        paths.append(str(folder / f"{i + 1:08d}.png"))
        cv2.imwrite(paths[-1], cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    return seq, paths


def _start():
    """`jvtrack trax` as the VOT toolkit starts it (stdin/stdout pipes), and its client (given a
    log callback, as the toolkit gives one: vot-trax 4.0.2's Client fails without a logger)."""
    process = subprocess.Popen([sys.executable, "-m", "jvtrack.cli", "trax", "--method", METHOD],
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, bufsize=0)
    return process, Client(stream=(process.stdin.fileno(), process.stdout.fileno()),
                           log=lambda message: None)


def _rect(region) -> np.ndarray:
    return np.asarray(region.bounds(), np.float64)


def _image(path):
    return {trax.ImageChannel.COLOR: trax.FileImage.create(path)}


def test_served_boxes_are_those_of_track(frames_on_disk):
    seq, paths = frames_on_disk
    process, client = _start()
    try:
        assert client.tracker_name == f"jvtrack-{METHOD}"
        assert client.region_formats == [trax.Region.RECTANGLE]
        first = trax.Rectangle.create(*(float(v) for v in seq.boxes[0]))
        objects, _ = client.initialize(_image(paths[0]), [(first, {})], {})
        served = [_rect(objects[0][0])]
        scores = [float(objects[0][1]["confidence"])]
        for path in paths[1:]:
            objects, _ = client.frame(_image(path), {}, [])  # 4.0.2 needs the []
            served.append(_rect(objects[0][0]))
            scores.append(float(objects[0][1]["confidence"]))
        client.quit()
        assert process.wait(timeout=60) == 0
    finally:
        process.kill()
    expected = jvtrack.track_outputs(seq.frames, seq.boxes[0], method=METHOD)
    # libtrax writes rectangles with 4 decimals
    np.testing.assert_allclose(np.stack(served), expected.box, rtol=0, atol=5e-5 + 1e-6)
    np.testing.assert_allclose(scores, expected.score, rtol=1e-5, atol=1e-6)
    assert np.abs(np.stack(served) - seq.boxes).max() > 0.5  # a real track, not the truth


def test_a_box_off_the_frame_ends_the_session_with_its_reason(frames_on_disk):
    _, paths = frames_on_disk
    process, client = _start()
    try:
        off = trax.Rectangle.create(500.0, 500.0, 20.0, 20.0)
        with pytest.raises(trax.TraxException, match="Server terminated the session: .*box"):
            client.initialize(_image(paths[0]), [(off, {})], {})
        assert process.wait(timeout=60) == 2
        err = process.stderr.read().decode()
    finally:
        process.kill()
    lines = err.strip().splitlines()
    assert lines[-1].startswith("jvtrack trax: error: ") and "box" in lines[-1]
    assert "Traceback" not in err
