"""The vote tracker follows a target that grows by 2x and shrinks back, with the correlation
filter's scale observation in 5.9 (decision record: "Vote tracker: a correlation filter")."""

import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack import evaluation
from jvtrack.trackers import driver, vote

# tracked / frozen mean |log(area / true area)| and AUC at the defaults
SIZE_ERROR_RATIO = 0.35  # measured 0.290
AUC = 0.77  # measured 0.810
MID_SIDE = 0.72  # box / true side at the largest size (a frozen box: 0.5); measured 0.777


def growing_target(num_frames: int = 61, *, height: int = 120, width: int = 160, seed: int = 0):
    """A target of four colored quadrants (each color unique in the frame) on a gray clutter of
    rectangles, drifting slowly right while its side grows from 20 to 40 px over the first half
    and shrinks back to 20 px over the second (2.3 % a frame).

    Returns:
      ``(frames (T, H, W, 3) uint8 RGB, boxes (T, 4) float64 [x, y, w, h])``, the box the exact
      pixel extent of the target (x the first column, w columns).
    """
    rng = np.random.default_rng(seed)
    bg = np.full((height, width, 3), 120.0)
    for _ in range(60):
        x0, y0 = rng.integers(0, width), rng.integers(0, height)
        bg[y0:y0 + rng.integers(3, 20), x0:x0 + rng.integers(3, 20)] = rng.uniform(60, 190)
    colors = np.array([[220, 40, 40], [40, 70, 220], [230, 210, 30], [40, 190, 60]], float)
    t = np.arange(num_frames)
    side = 20.0 * 2.0 ** (1.0 - np.abs(2.0 * t / (num_frames - 1) - 1.0))
    cx, cy = 0.4 * width + 0.1 * width * t / (num_frames - 1), height / 2
    frames = np.empty((num_frames, height, width, 3), np.uint8)
    boxes = np.empty((num_frames, 4))
    for i in range(num_frames):
        img = bg.copy()
        n = int(round(side[i]))
        x0, y0 = int(round(cx[i] - n / 2)), int(round(cy - n / 2))
        h2 = n // 2
        img[y0:y0 + h2, x0:x0 + h2] = colors[0]
        img[y0:y0 + h2, x0 + h2:x0 + n] = colors[1]
        img[y0 + h2:y0 + n, x0:x0 + h2] = colors[2]
        img[y0 + h2:y0 + n, x0 + h2:x0 + n] = colors[3]
        img += rng.normal(0.0, 3.0, img.shape)
        frames[i] = np.clip(img, 0, 255).astype(np.uint8)
        boxes[i] = (x0, y0, n, n)
    return frames, boxes


def _size_error(pred, gt):
    return float(np.mean(np.abs(np.log(pred[:, 2] * pred[:, 3] / (gt[:, 2] * gt[:, 3])))))


@pytest.fixture(scope="module")
def run():
    frames, gt = growing_target()
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    out = driver.track_sequence(vote.TRACKER, frames, gt[0].astype(np.float32),
                                jnp.int32(len(frames)), hw, config=vote.DEFAULT,
                                params=vote.default_params())
    return gt, np.concatenate([gt[:1], np.asarray(out.box, np.float64)])


def test_scale_search_follows_growth_and_shrinkage(run):
    gt, pred = run
    frozen = np.tile(gt[:1], (len(gt), 1))
    ratio = _size_error(pred, gt) / _size_error(frozen, gt)
    auc = float(evaluation.sequence_metrics(pred, gt).auc)
    assert ratio < SIZE_ERROR_RATIO, ratio
    mid, end = len(gt) // 2, len(gt) - 1
    assert MID_SIDE < pred[mid, 2] / gt[mid, 2] < 1.25, (pred[mid], gt[mid])  # grown to 2x
    assert 0.8 < pred[end, 2] / gt[end, 2] < 1.25, (pred[end], gt[end])  # and back
    assert auc > AUC, auc
