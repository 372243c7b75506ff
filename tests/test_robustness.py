"""OTB's TRE and SRE (jvtrack.robustness) against hand-computed cases of the toolkit's rules."""

import numpy as np
import pytest

from jvtrack import robustness
from jvtrack.evaluation import sequence_metrics
from jvtrack.synthetic import make_sequence


def test_tre_starts_of_40_frames_skip_frame_10():
    # 21 candidates (frames 0..20 leave >= 20 frames); floor(k * 21 / 19), k = 0..18, then 20
    expected = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
    np.testing.assert_array_equal(robustness.tre_starts(40), expected)


def test_tre_starts_of_100_frames():
    # 81 candidates: floor(k * 81 / 19) = floor(k * 4.263...)
    expected = [0, 4, 8, 12, 17, 21, 25, 29, 34, 38, 42, 46, 51, 55, 59, 63, 68, 72, 76, 80]
    starts = robustness.tre_starts(100)
    np.testing.assert_array_equal(starts, expected)
    assert starts.dtype.kind == "i"


def test_tre_starts_skip_invalid_ground_truth():
    gt = np.tile([5.0, 5.0, 10.0, 10.0], (30, 1))
    gt[0] = np.nan  # not annotated
    gt[5, 2] = 0  # empty
    gt[7, 0] = -1.5  # left of the toolkit's first pixel column
    # candidates (frames <= 20 with a usable box): 1-4, 6, 8-20 (18 of them);
    # floor(k * 18 / 4), k = 0..3 -> positions 0, 4, 9, 13; then 17
    starts = robustness.tre_starts(30, segments=5, min_length=10, gt=gt)
    np.testing.assert_array_equal(starts, [1, 6, 12, 16, 20])


def test_tre_starts_too_short_or_wrong_input():
    with pytest.raises(ValueError, match="TRE needs 20 start frames.*38 frames has 19"):
        robustness.tre_starts(38)
    with pytest.raises(ValueError, match="segments >= 2"):
        robustness.tre_starts(40, segments=1)
    with pytest.raises(ValueError, match="rows for 40 frames"):
        robustness.tre_starts(40, gt=np.zeros((39, 4)))
    with pytest.raises(ValueError, match=r"\(T, 4\)"):
        robustness.start_candidates(np.zeros((40, 3)))


# [10, 20, 25, 42] 0-based = the toolkit's x = 11, y = 21, last column 35, last row 62;
# 0.1 w = 2.5 (ceil 3, MATLAB round 3), 0.1 h = 4.2 (ceil 5, round 4); center (23.5, 42)
HAND_BOX = [10.0, 20.0, 25.0, 42.0]
HAND_SRE = [
    [7, 20, 25, 42],  # left: x - 3
    [13, 20, 25, 42],  # right
    [10, 15, 25, 42],  # up: y - 5
    [10, 25, 25, 42],  # down
    [8, 16, 27, 46],  # top_left: x = round(8.5) = 9, y = round(16.8) = 17 (1-based), corner kept
    [10, 16, 28, 46],  # top_right: last column round(37.5) = 38
    [8, 20, 27, 46],  # bottom_left: last row round(66.2) = 66
    [10, 20, 28, 46],  # bottom_right
    [13, 24, 20, 34],  # 0.8: round([13.5, 25.2, 20, 33.6])
    [11, 22, 23, 38],  # 0.9: round([12.25, 23.1, 22.5, 37.8]) (22.5 -> 23: half away from 0)
    [9, 18, 28, 46],  # 1.1: round([9.75, 18.9, 27.5, 46.2])
    [8, 16, 30, 50],  # 1.2: round([8.5, 16.8, 30, 50.4])
]


def test_sre_boxes_hand_computed():
    boxes = robustness.sre_boxes(HAND_BOX)
    assert boxes.shape == (12, 4) and len(robustness.SRE_SHIFTS) == 12
    np.testing.assert_array_equal(boxes, HAND_SRE)


def test_sre_boxes_clipped_to_the_image():
    # at the top-left corner of a 40 x 26 image: the toolkit moves x, y to the first pixel
    # (size kept), then cuts w, h at the last pixel
    boxes = robustness.sre_boxes([0.0, 0.0, 25.0, 42.0], image_hw=(40, 26))
    shifts = dict(zip(robustness.SRE_SHIFTS, boxes.tolist()))
    assert shifts["left"] == [0, 0, 25, 40]
    assert shifts["right"] == [3, 0, 23, 40]
    assert shifts["scale_1.2"] == [0, 0, 26, 40]
    assert shifts["scale_0.8"] == [3, 4, 20, 34]  # inside: unchanged by the clipping


def test_sre_boxes_bad_box():
    for bad in ([0, 0, 0, 5], [0, 0, 5, -1], [np.nan, 0, 5, 5], [0, 0, 5]):
        with pytest.raises(ValueError, match="SRE needs a box"):
            robustness.sre_boxes(bad)


@pytest.fixture(scope="module")
def small():
    return make_sequence(num_frames=40, height=96, width=128)


def _oracle(fail_from):
    """A predictor that returns the ground truth before frame ``fail_from`` and a box far away
    (IoU 0) from it on."""

    def track(frames, runs, gt):
        out = []
        for s in runs.starts:
            p = np.array(gt[s:], np.float32)
            p[max(fail_from - s, 0):, :2] += 1000.0
            out.append(p)
        return out

    return track


def test_tre_pools_frames_over_runs(small):
    frames, gt = small
    oracle = _oracle(30)
    runs, per_run, pooled = robustness.evaluate(
        "TRE", frames, gt, track=lambda f, r: oracle(f, r, gt))
    np.testing.assert_array_equal(runs.starts, robustness.tre_starts(40))
    # run s: 40 - s frames, 30 - s of them perfect (IoU 1 > t for 20 of the 21 thresholds);
    # starts sum to 200, so pooled success = (600 - 200) / (800 - 200) = 2/3
    assert int(pooled.num_frames) == 600
    np.testing.assert_allclose(pooled.success[:20], 2 / 3, rtol=1e-6)
    assert pooled.success[20] == 0
    np.testing.assert_allclose(pooled.auc, 40 / 63, rtol=1e-6)
    # the mean of the runs' own AUCs differs: the runs are weighed by their frames
    run_mean = np.mean(20 / 21 * (30 - runs.starts) / (40 - runs.starts))
    np.testing.assert_allclose(per_run.auc, 20 / 21 * (30 - runs.starts) / (40 - runs.starts),
                               rtol=1e-6)
    assert abs(run_mean - 40 / 63) > 0.01


def test_perfect_predictor_sre_and_ope(small):
    frames, gt = small
    perfect = _oracle(10**6)
    for protocol, count in (("SRE", 12), ("OPE", 1)):
        runs, per_run, pooled = robustness.evaluate(
            protocol, frames, gt, track=lambda f, r: perfect(f, r, gt))
        assert len(runs.starts) == count and np.all(runs.starts == 0)
        np.testing.assert_allclose(pooled.auc, 20 / 21, rtol=1e-6)
        assert int(pooled.num_frames) == 40 * count
    np.testing.assert_array_equal(
        robustness.protocol_runs("SRE", gt, image_hw=(96, 128)).boxes,
        robustness.sre_boxes(gt[0], image_hw=(96, 128)))


def test_ope_run_equals_sequence_metrics(small):
    frames, gt = small
    pred = np.array(gt, np.float32)
    pred[5:, 0] += np.linspace(0, 30, 35, dtype=np.float32)  # drifting right
    runs, _, pooled = robustness.evaluate("OPE", frames, gt, track=lambda f, r: [pred])
    direct = sequence_metrics(pred, gt)
    for name in ("success", "precision", "auc", "mean_cle", "voc"):
        np.testing.assert_allclose(getattr(pooled, name), getattr(direct, name), rtol=1e-6)


def test_score_runs_checks_prediction_lengths(small):
    _, gt = small
    runs = robustness.protocol_runs("TRE", gt)
    with pytest.raises(ValueError, match="20 runs but 19"):
        robustness.score_runs(gt, runs, [gt] * 19)
    with pytest.raises(ValueError, match=r"run 1 starts at frame 1 of 40: expected \(39, 4\)"):
        robustness.score_runs(gt, runs, [gt[s:] for s in runs.starts[:1]] + [gt] * 19)
    with pytest.raises(ValueError, match="unknown protocol"):
        robustness.protocol_runs("OPER", gt)


def test_track_runs_streams_each_segment_from_its_start(small, monkeypatch):
    """Each run is jvtrack.track on the stream of frames from its start, with its own box and
    the shared options; results come back in run order (measured on Couple: the streamed
    boxes equal the whole-array ones exactly)."""
    frames, gt = small
    calls = []

    def fake_track(stream, box, **options):
        seen = np.stack(list(stream))
        calls.append((len(seen), options["method"], options["params"]))
        np.testing.assert_array_equal(seen, frames[len(frames) - len(seen):])
        return np.tile(np.asarray(box, np.float32), (len(seen), 1))

    monkeypatch.setattr(robustness.api, "track", fake_track)
    runs = robustness.Runs("TRE", np.array([0, 17, 5]), np.asarray(gt, np.float64)[[0, 17, 5]])
    boxes = robustness.track_runs(frames, runs, method="vote", params="p", workers=1)
    assert [b.shape for b in boxes] == [(40, 4), (23, 4), (35, 4)]
    for b, s in zip(boxes, runs.starts):
        np.testing.assert_array_equal(b[0], gt[s])
    assert calls == [(40, "vote", "p"), (35, "vote", "p"), (23, "vote", "p")]  # longest first
    with pytest.raises(ValueError, match="SRE run 0 box"):
        robustness.track_runs(frames, robustness.Runs("SRE", np.array([0]),
                                                      np.array([[500.0, 0, 5, 5]])))
    with pytest.raises(ValueError, match="uint8"):
        robustness.track_runs(frames.astype(np.float32), runs)


def _absent(gt, rows):
    gt = np.array(gt, np.float64)
    gt[rows] = np.nan  # the target is absent there
    return gt


def test_ope_and_sre_start_at_the_first_frame_with_a_box(small):
    frames, gt = small
    gt = _absent(gt, [0, 1, 2, 20, 21])
    perfect = _oracle(10**6)
    for protocol, count in (("OPE", 1), ("SRE", 12)):
        runs, _, pooled = robustness.evaluate(
            protocol, frames, gt, track=lambda f, r: perfect(f, r, gt))
        np.testing.assert_array_equal(runs.starts, [3] * count)
        assert int(pooled.num_frames) == (40 - 3 - 2) * count  # absent frames left out
        np.testing.assert_allclose(pooled.auc, 20 / 21, rtol=1e-6)
    np.testing.assert_array_equal(robustness.protocol_runs("SRE", gt).boxes,
                                  robustness.sre_boxes(gt[3]))
    with pytest.raises(ValueError, match="OPE needs a frame with valid ground truth"):
        robustness.protocol_runs("OPE", _absent(gt, slice(None)))


@pytest.mark.parametrize("method", ["color", "vote"])
def test_trackers_run_and_are_scored_around_absent_targets(small, method):
    """jvtrack's trackers (robustness.track_runs, as evaluate runs them) on a ground truth with
    absent frames, the first ones included: the run starts at the first box and has a box in
    every frame, absent frames are not scored, and the score is the OPE of those boxes. A
    tracker sees only the first valid box, through the driver all methods share, so two methods
    stand for all (the concept tracker's stream compiles for minutes on two cores)."""
    frames, gt = small
    gt = _absent(gt, [0, 1, 20, 21, 22])
    tracked = []

    def track(f, runs):
        tracked.extend(robustness.track_runs(f, runs, method=method, workers=1))
        return tracked

    runs, _, pooled = robustness.evaluate("OPE", frames, gt, track=track)
    np.testing.assert_array_equal(runs.starts, [2])
    (boxes,) = tracked
    assert boxes.shape == (38, 4) and np.isfinite(boxes).all()
    np.testing.assert_allclose(boxes[0], gt[2], rtol=1e-6)
    assert int(pooled.num_frames) == 40 - 2 - 3 and 0 <= float(pooled.auc) <= 1
    direct = sequence_metrics(boxes, gt[2:])
    np.testing.assert_allclose(pooled.auc, direct.auc, rtol=1e-6)
    assert int(direct.num_frames) == int(pooled.num_frames)
