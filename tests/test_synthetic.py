"""The embedded synthetic sequence: deterministic, exact ground truth, and hard enough."""

import cv2
import numpy as np
import pytest

from jvtrack.evaluation import sequence_metrics
from jvtrack.sequences import iter_frames, load_frames
from jvtrack.synthetic import (
    DISTRACTOR_RGB,
    PILLAR_RGB,
    SPOT_RGB,
    TARGET_RGB,
    make_sequence,
    synthetic_sequence,
)


@pytest.fixture(scope="module")
def seq():
    return make_sequence()


def test_shapes_and_determinism(seq):
    frames, boxes = seq
    assert frames.shape == (150, 240, 320, 3) and frames.dtype == np.uint8
    assert boxes.shape == (150, 4) and boxes.dtype == np.float32
    again = make_sequence()
    np.testing.assert_array_equal(again.frames, frames)
    np.testing.assert_array_equal(again.boxes, boxes)
    other = make_sequence(num_frames=20, height=120, width=160, seed=1)
    assert other.frames.shape == (20, 120, 160, 3)
    assert not np.array_equal(
        other.frames[0], make_sequence(num_frames=20, height=120, width=160).frames[0]
    )
    with pytest.raises(ValueError, match="num_frames"):
        make_sequence(num_frames=1)


def test_boxes_inside_image(seq):
    _, boxes = seq
    assert np.all(boxes[:, :2] >= 0) and np.all(boxes[:, 2:] > 0)
    assert np.all(boxes[:, 0] + boxes[:, 2] <= 320) and np.all(boxes[:, 1] + boxes[:, 3] <= 240)


def _target_extent(frame_rgb, gain=1.0):
    """Bounds of the largest region of target colors (body or spots), found by color."""
    f = frame_rgb.astype(float)
    near = lambda c: np.all(np.abs(f - gain * c) < 30, axis=-1)
    mask = (near(TARGET_RGB) | near(SPOT_RGB)).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask)
    x, y, w, h, _ = stats[1 + np.argmax(stats[1:, 4])]
    return np.array([x, y, w, h], float)


def test_ground_truth_is_the_drawn_extent(seq):
    frames, boxes = seq
    for t in (0, 20, 35):  # full brightness, away from the pillar
        np.testing.assert_allclose(_target_extent(frames[t]), boxes[t], atol=1)


def test_hard_enough(seq):
    frames, boxes = seq
    stay = np.repeat(boxes[:1], len(boxes), axis=0)
    assert float(sequence_metrics(stay, boxes).auc) < 0.15  # measured 0.07
    centers = boxes[:, :2] + boxes[:, 2:] / 2
    span = centers.max(0) - centers.min(0)
    assert span[0] > 0.5 * 320 and span[1] > 0.5 * 240  # moves on both axes
    area = boxes[:, 2] * boxes[:, 3]
    assert area.max() / area.min() > 1.5  # size change
    assert np.abs(np.diff(boxes[:, 2] / boxes[:, 3])).max() > 0.02  # shape change (deformation)


def test_occlusion_illumination_and_distractor(seq):
    frames, boxes = seq
    pillar = np.all(np.abs(frames[0].astype(float) - PILLAR_RGB) < 15, axis=-1).all(axis=0)
    cols = np.flatnonzero(pillar)
    assert cols.size > 5
    x0, x1 = boxes[:, 0], boxes[:, 0] + boxes[:, 2]
    occluded = (x0 < cols.min()) & (x1 > cols.max() + 1)  # the pillar crosses the box
    assert 3 <= occluded.sum() < 40  # partial, for some frames
    # brightness ramp: the scene darkens to about 60 %
    mean = frames.reshape(150, -1).mean(axis=1)
    assert mean.min() < 0.7 * mean[0] and mean[-1] > 0.9 * mean[0]
    # distractor: similar hue (within 25 degrees), different color
    hsv = lambda c: cv2.cvtColor(np.uint8([[c]]), cv2.COLOR_RGB2HSV_FULL)[0, 0].astype(float)
    ht, hd = hsv(TARGET_RGB), hsv(DISTRACTOR_RGB)
    assert abs(ht[0] - hd[0]) * 360 / 256 < 25 and abs(ht[1] - hd[1]) > 40
    dmask = np.all(np.abs(frames[0].astype(float) - DISTRACTOR_RGB) < 20, axis=-1)
    assert dmask.sum() > 500  # drawn


def test_as_sequence():
    s = synthetic_sequence(num_frames=10, height=96, width=128)
    assert (
        s.name == "synthetic" and s.frames.shape == (10, 96, 128, 3) and s.boxes.dtype == np.float64
    )
    assert len(list(iter_frames(s))) == 10 and load_frames(s).shape == (10, 96, 128, 3)
