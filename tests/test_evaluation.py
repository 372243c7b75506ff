"""OTB one-pass evaluation: hand-computed cases, the NaN/invalid rules, and an independent
straightforward numpy loop as the reference."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.evaluation import (
    SequenceMetrics,
    batch_metrics,
    center_error,
    fill_predictions,
    mean_metrics,
    metrics_from_dict,
    metrics_to_dict,
    overlap,
    sequence_metrics,
)


def reference_metrics(pred, gt):
    """The protocol written out frame by frame in float64, independent of the jax code."""
    pred = np.array(pred, np.float64)
    gt = np.array(gt, np.float64)
    used = []
    last = gt[0]
    for t in range(len(pred)):
        p = pred[t]
        if t == 0:
            p = gt[0]
        elif np.any(np.isnan(p)) or p[2] <= 0 or p[3] <= 0:
            p = last
        used.append(p)
        last = p
    ious, cles = [], []
    for p, g in zip(used, gt):
        if np.any(np.isnan(g)) or g[2] <= 0 or g[3] <= 0:
            continue
        ix = max(0.0, min(p[0] + p[2], g[0] + g[2]) - max(p[0], g[0]))
        iy = max(0.0, min(p[1] + p[3], g[1] + g[3]) - max(p[1], g[1]))
        inter = ix * iy
        ious.append(inter / (p[2] * p[3] + g[2] * g[3] - inter))
        cles.append(
            math.hypot(p[0] + p[2] / 2 - g[0] - g[2] / 2, p[1] + p[3] / 2 - g[1] - g[3] / 2)
        )
    ious, cles = np.array(ious), np.array(cles)
    success = np.array([np.mean(ious > k / 20) for k in range(21)])
    precision = np.array([np.mean(cles <= t) for t in range(51)])
    return dict(
        success=success,
        precision=precision,
        auc=success.mean(),
        precision20=precision[20],
        mean_cle=cles.mean(),
        voc=np.mean(ious > 0.5),
        num_frames=len(ious),
    )


def random_case(rng, T, *, bad_pred=0.2, bad_gt=0.15):
    gt = np.column_stack([rng.uniform(0, 100, (T, 2)), rng.uniform(5, 40, (T, 2))])
    pred = gt + rng.normal(0, 8, (T, 4))
    bad = rng.random(T) < bad_pred
    pred[bad & (rng.random(T) < 0.5)] = np.nan
    pred[bad, 2] = np.where(np.isnan(pred[bad, 2]), np.nan, -1.0)
    badg = rng.random(T) < bad_gt
    badg[0] = False
    gt[badg & (rng.random(T) < 0.5)] = np.nan
    gt[badg, 3] = np.where(np.isnan(gt[badg, 3]), np.nan, 0.0)
    return pred.astype(np.float32), gt.astype(np.float32)


T_PAD = 128  # every case is padded to this length, so the tests share one compiled function


def metrics(pred, gt) -> SequenceMetrics:
    """sequence_metrics on the case padded with NaN rows (which the protocol leaves out)."""
    pred, gt = np.asarray(pred, np.float32), np.asarray(gt, np.float32)
    pad = np.full((T_PAD - len(pred), 4), np.nan, np.float32)
    return sequence_metrics(np.concatenate([pred, pad]), np.concatenate([gt, pad]))


def assert_matches(m: SequenceMetrics, ref: dict):
    d = metrics_to_dict(m)
    for key in ("success", "precision", "auc", "precision20", "voc"):
        np.testing.assert_allclose(d[key], ref[key], atol=1e-6, err_msg=key)
    np.testing.assert_allclose(d["mean_cle"], ref["mean_cle"], rtol=1e-5)
    assert d["num_frames"] == ref["num_frames"]


def test_overlap_hand_computed():
    a = jnp.array([0.0, 0.0, 10.0, 10.0])
    cases = {
        (0.0, 0.0, 10.0, 10.0): 1.0,
        (5.0, 0.0, 10.0, 10.0): 50 / 150,  # half shifted: inter 50, union 150
        (5.0, 5.0, 10.0, 10.0): 25 / 175,
        (10.0, 0.0, 10.0, 10.0): 0.0,  # touching edges: x2 = x + w, no overlap
        (2.0, 2.0, 4.0, 4.0): 16 / 100,  # inside
        (30.0, 30.0, 5.0, 5.0): 0.0,
    }
    for b, expected in cases.items():
        assert float(overlap(a, jnp.array(b))) == pytest.approx(expected, abs=1e-7), b
    # continuous, not pixel-counting: fractional offsets
    assert float(overlap(a, jnp.array([0.5, 0.0, 10.0, 10.0]))) == pytest.approx(95 / 105, abs=1e-6)


def test_center_error_hand_computed():
    assert float(
        center_error(jnp.array([0.0, 0, 10, 10]), jnp.array([3.0, 4, 10, 10]))
    ) == pytest.approx(5.0)
    # centers (5, 5) and (2 + 3, 1 + 4) coincide although the boxes differ
    assert float(
        center_error(jnp.array([0.0, 0, 10, 10]), jnp.array([2.0, 1, 6, 8]))
    ) == pytest.approx(0.0)


def test_success_curve_is_strict_and_auc_is_the_mean():
    gt = np.tile([0.0, 0.0, 10.0, 10.0], (4, 1))
    pred = np.array(
        [
            [50, 50, 3, 3],  # frame 0: replaced by the ground truth -> IoU 1
            [0, 0, 10, 5],  # IoU exactly 0.5
            [5, 0, 10, 10],  # IoU 1/3
            [20, 20, 10, 10],
        ],
        np.float32,
    )  # IoU 0
    m = metrics(pred, gt)
    expected = np.array(
        [0.75] * 7 + [0.5] * 3 + [0.25] * 10 + [0.0]
    )  # t=0..0.3, 0.35..0.45, 0.5..0.95, 1
    np.testing.assert_allclose(m.success, expected, atol=1e-7)
    assert float(m.auc) == pytest.approx(9.25 / 21, abs=1e-7)
    assert float(m.voc) == pytest.approx(0.25)  # IoU == 0.5 is not a VOC success (strict)
    # center errors: 0, 2.5 (height halved), 5, 20 * sqrt(2)
    cles = [0.0, 2.5, 5.0, 20 * math.sqrt(2)]
    assert float(m.mean_cle) == pytest.approx(np.mean(cles), rel=1e-6)
    assert float(m.precision20) == pytest.approx(0.75)
    np.testing.assert_allclose(
        m.precision[:6], [0.25, 0.25, 0.25, 0.5, 0.5, 0.75]
    )  # CLE <= 5 inclusive
    assert int(m.num_frames) == 4


def test_invalid_predictions_take_the_previous_result():
    gt = np.tile([0.0, 0.0, 10.0, 10.0], (5, 1))
    pred = np.array(
        [
            [np.nan] * 4,  # frame 0 -> gt
            [np.nan] * 4,  # -> frame 0's result, the gt
            [5, 0, 10, 10],
            [5, 0, 0, 10],  # w <= 0 -> frame 2's result
            [5, 0, 10, -3],
        ],
        np.float32,
    )  # h <= 0 -> still frame 2's result
    filled = np.asarray(fill_predictions(pred, gt))
    np.testing.assert_array_equal(
        filled, [[0, 0, 10, 10], [0, 0, 10, 10], [5, 0, 10, 10], [5, 0, 10, 10], [5, 0, 10, 10]]
    )
    m = metrics(pred, gt)
    assert float(m.success[0]) == 1.0
    assert float(m.success[10]) == pytest.approx(2 / 5)  # IoU 1, 1, 1/3, 1/3, 1/3 > 0.5


def test_invalid_ground_truth_is_left_out_like_football1():
    """Football1-like: 81 frames tracked, annotations only for the first 74 (NaN after), and an
    unannotated frame inside (w = 0)."""
    rng = np.random.default_rng(1)
    pred, gt = random_case(rng, 81, bad_pred=0.1, bad_gt=0.0)
    gt[74:] = np.nan
    gt[30, 2] = 0.0
    m = metrics(pred, gt)
    assert int(m.num_frames) == 73
    assert_matches(m, reference_metrics(pred, gt))
    # The left-out frames do not matter: changing the predictions there changes nothing
    # except through the previous-result rule, which the trailing frames cannot affect.
    pred2 = pred.copy()
    pred2[74:] = 1000.0
    np.testing.assert_array_equal(np.asarray(metrics(pred2, gt).success), np.asarray(m.success))


@pytest.mark.parametrize("seed", range(6))
def test_matches_the_numpy_loop(seed):
    rng = np.random.default_rng(seed)
    pred, gt = random_case(rng, int(rng.integers(2, T_PAD)))
    assert_matches(metrics(pred, gt), reference_metrics(pred, gt))


def test_perfect_and_constant_predictions():
    rng = np.random.default_rng(3)
    _, gt = random_case(rng, 40, bad_gt=0.0)
    m = metrics(gt, gt)
    np.testing.assert_allclose(m.success[:-1], 1.0)
    assert float(m.success[-1]) == 0.0  # IoU 1 is not > 1
    assert float(m.auc) == pytest.approx(20 / 21)
    assert float(m.precision20) == 1.0 and float(m.mean_cle) == 0.0


def test_jit_equals_eager_and_no_retrace():
    rng = np.random.default_rng(4)
    pred, gt = random_case(rng, T_PAD)
    jitted = sequence_metrics(pred, gt)
    eager = sequence_metrics.__wrapped__(jnp.asarray(pred), jnp.asarray(gt))
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, atol=1e-6), jitted, eager)
    before = sequence_metrics._cache_size()
    pred2, gt2 = random_case(rng, T_PAD)
    sequence_metrics(pred2, gt2)
    assert sequence_metrics._cache_size() == before


def test_vmap_equals_loop_with_nan_padding():
    rng = np.random.default_rng(5)
    cases = [random_case(rng, T) for T in (20, 33, 50)]
    T = T_PAD
    preds = np.full((3, T, 4), np.nan, np.float32)
    gts = np.full((3, T, 4), np.nan, np.float32)
    for i, (p, g) in enumerate(cases):
        preds[i, : len(p)], gts[i, : len(g)] = p, g
    batched = batch_metrics(preds, gts)
    for i, (p, g) in enumerate(cases):
        one = metrics(p, g)
        jax.tree.map(lambda a, b, i=i: np.testing.assert_allclose(a[i], b, atol=1e-6), batched, one)
    stacked = mean_metrics(batched)
    listed = mean_metrics([metrics(p, g) for p, g in cases])
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, atol=1e-6), stacked, listed)


def test_mean_over_sequences_weighs_sequences_equally():
    gt = np.tile([0.0, 0.0, 10.0, 10.0], (10, 1))
    good = metrics(gt, gt)  # 10 frames, AUC 20/21
    bad_gt = np.tile([0.0, 0.0, 10.0, 10.0], (2, 1))
    bad = metrics(np.array([[0, 0, 10, 10], [50, 50, 10, 10]], np.float32), bad_gt)  # AUC 10/21
    m = mean_metrics([good, bad])
    assert float(m.auc) == pytest.approx((20 / 21 + 10 / 21) / 2, abs=1e-7)
    np.testing.assert_allclose(m.success, (np.asarray(good.success) + np.asarray(bad.success)) / 2)
    assert int(m.num_frames) == 12
    assert float(m.mean_cle) == pytest.approx((0 + math.hypot(50, 50) / 2) / 2, rel=1e-6)
    with pytest.raises(ValueError, match="at least one"):
        mean_metrics([])


def test_metrics_to_dict_and_shape_errors():
    gt = np.tile([0.0, 0.0, 10.0, 10.0], (3, 1))
    d = metrics_to_dict(metrics(gt, gt))
    assert isinstance(d["auc"], float) and isinstance(d["num_frames"], int)
    assert len(d["success"]) == 21 and len(d["precision"]) == 51
    with pytest.raises(ValueError, match=r"\(T, 4\)"):
        sequence_metrics(gt[:, :3], gt[:, :3])
    with pytest.raises(ValueError, match=r"\(T, 4\)"):
        sequence_metrics(gt[:2], gt)


def test_metrics_from_dict_round_trip_and_errors():
    gt = np.tile([0.0, 0.0, 10.0, 10.0], (4, 1))
    pred = gt + np.array([[0.0, 0, 0, 0], [3, 0, 0, 0], [6, 0, 0, 0], [30, 0, 0, 0]])
    m = metrics(pred, gt)
    back = metrics_from_dict(json.loads(json.dumps(metrics_to_dict(m))))
    for name in SequenceMetrics._fields:
        np.testing.assert_allclose(np.asarray(getattr(back, name)), np.asarray(getattr(m, name)),
                                   rtol=1e-6, err_msg=name)
    assert back.num_frames.dtype == jnp.int32
    d = metrics_to_dict(m)
    with pytest.raises(ValueError, match=r"missing fields \['voc'\]"):
        metrics_from_dict({k: v for k, v in d.items() if k != "voc"})
    with pytest.raises(ValueError, match=r"unknown fields \['fps'\]"):
        metrics_from_dict({**d, "fps": 1.0})
    with pytest.raises(ValueError, match=r"success has shape \(20,\)"):
        metrics_from_dict({**d, "success": d["success"][:20]})
    with pytest.raises(ValueError, match=r"auc has shape \(1,\)"):
        metrics_from_dict({**d, "auc": [d["auc"]]})
    with pytest.raises(ValueError, match="auc is not numeric"):
        metrics_from_dict({**d, "auc": "high"})
