"""The vote tracker follows a target that grows by 2x and shrinks back: by default with the
correlation filter's scale observation, and with chapter 5's opt-in scale observations (5.9)
without the filter (docs/decisions.md, "Vote tracker: following scale", "a correlation
filter")."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack import evaluation
from jvtrack.trackers import driver, vote

# tracked / frozen mean |log(area / true area)| and AUC: (opt-in observations, the default)
SIZE_ERROR_RATIO = {"observations": 0.15, "default": 0.35}  # measured 0.070, 0.290
AUC = {"observations": 0.85, "default": 0.77}  # measured 0.921, 0.810
# box / true side at the largest size (a frozen box: 0.5); measured 0.974, 0.777
MID_SIDE = {"observations": 0.8, "default": 0.72}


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


# the opt-in scale observations (benchmarks/vote_scale.py "maps+votes"; not the default, see
# docs/decisions.md): scale-aware confidence maps, scale-space votes, a looser scale prior
SETUPS = {
    # without the filter, chapter 5's two scale observations (benchmarks/vote_scale.py
    # "maps+votes") with a looser scale prior
    "observations": (dataclasses.replace(vote.DEFAULT, appearance=False,
                                         map_scales=(0.9, 0.95, 1.0, 1.05, 1.1), scale_votes=True),
                     vote.default_params(scale_vote_weight=0.5, temperature=0.03)),
    "default": (vote.DEFAULT, vote.default_params()),
}


@pytest.fixture(scope="module", params=list(SETUPS))
def run(request):
    config, params = SETUPS[request.param]
    frames, gt = growing_target()
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    out = driver.track_sequence(vote.TRACKER, frames, gt[0].astype(np.float32),
                                jnp.int32(len(frames)), hw, config=config, params=params)
    return request.param, gt, np.concatenate([gt[:1], np.asarray(out.box, np.float64)])


def test_scale_search_follows_growth_and_shrinkage(run):
    name, gt, pred = run
    frozen = np.tile(gt[:1], (len(gt), 1))
    ratio = _size_error(pred, gt) / _size_error(frozen, gt)
    auc = float(evaluation.sequence_metrics(pred, gt).auc)
    assert ratio < SIZE_ERROR_RATIO[name], ratio
    mid, end = len(gt) // 2, len(gt) - 1
    assert MID_SIDE[name] < pred[mid, 2] / gt[mid, 2] < 1.25, (pred[mid], gt[mid])  # grown to 2x
    assert 0.8 < pred[end, 2] / gt[end, 2] < 1.25, (pred[end], gt[end])  # and back
    assert auc > AUC[name], auc


def test_map_scales_are_checked():
    with pytest.raises(ValueError, match="map_scales"):
        vote.VoteConfig(map_scales=(1.0, 0.0))
    with pytest.raises(ValueError, match="map_scales"):
        vote.VoteConfig(map_scales=())
