"""Stereo calibration against cv2.stereoCalibrate (CALIB_USE_INTRINSIC_GUESS) and the truth."""

import glob

import cv2
import numpy as np
import pytest

from jvtrack.calibration import camera, chessboard, stereo_calibration

BOARD = chessboard.Board(9, 6, 1.0)
SIZE = (640, 480)


pytestmark = pytest.mark.usefixtures("float64")


def _angle_deg(r_a, r_b):
    return np.degrees(np.arccos(np.clip((np.trace(r_a @ r_b.T) - 1) / 2, -1, 1)))


@pytest.fixture(scope="module")
def shared_pairs(shared_data):
    data = shared_data("calibration", "opencv_stereo_9x6")
    left = chessboard.detect(sorted(glob.glob(str(data / "left*.jpg"))), BOARD)
    right = chessboard.detect(sorted(glob.glob(str(data / "right*.jpg"))), BOARD)
    assert left.failed == [] and right.failed == []
    return left.corners, right.corners


def test_shared_set_matches_cv2_stereo_calibrate(shared_pairs):
    cl, cr = shared_pairs
    obj = BOARD.object_points()
    ours = stereo_calibration.calibrate_views(obj, cl, cr, SIZE)
    o32 = [obj.astype(np.float32)] * len(cl)
    l32 = [c.astype(np.float32)[:, None] for c in cl]
    r32 = [c.astype(np.float32)[:, None] for c in cr]
    _, k1, d1, _, _ = cv2.calibrateCamera(o32, l32, SIZE, None, None)
    _, k2, d2, _, _ = cv2.calibrateCamera(o32, r32, SIZE, None, None)
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    rms, k1, d1, k2, d2, r, t, _, _ = cv2.stereoCalibrate(
        o32, l32, r32, k1, d1, k2, d2, SIZE, flags=cv2.CALIB_USE_INTRINSIC_GUESS, criteria=criteria
    )
    assert bool(ours.converged)
    assert abs(ours.rms - rms) <= 0.01 * rms
    assert abs(np.linalg.norm(ours.T) - np.linalg.norm(t)) <= 0.005 * np.linalg.norm(t)
    assert _angle_deg(ours.R, r) <= 0.05
    # Same cost and optimum: the agreement is much tighter than the targets.
    np.testing.assert_allclose(ours.T, t.ravel(), atol=1e-5)
    np.testing.assert_allclose(
        ours.intrinsics_left[:4], [k1[0, 0], k1[1, 1], k1[0, 2], k1[1, 2]], rtol=1e-6
    )
    np.testing.assert_allclose(ours.intrinsics_right[4:], d2.ravel(), atol=1e-5)
    assert ours.T[0] < 0  # the right camera sits at +x of the left: X_r = R X_l + T
    assert ours.per_view_rms.shape == (13, 2)
    assert np.all(np.isfinite(np.sqrt(np.diag(ours.covariance))))


def test_synthetic_stereo_recovers_relative_pose():
    rng = np.random.default_rng(0)
    il = np.array([540.0, 530.0, 331.0, 246.0, -0.25, 0.08, 0.001, -0.0015, -0.01])
    ir = np.array([545.0, 541.0, 318.0, 238.0, -0.2, 0.05, -0.001, 0.002, 0.0])
    r_true, t_true = np.array([0.01, -0.03, 0.02]), np.array([-3.3, 0.05, 0.1])
    obj = BOARD.object_points()
    kl, dl = (np.asarray(a) for a in camera.to_opencv(il))
    kr, dr = (np.asarray(a) for a in camera.to_opencv(ir))
    cl, cr = [], []
    for _ in range(13):
        rvec = np.r_[rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.3, 0.3)]
        tvec = (
            -cv2.Rodrigues(rvec)[0] @ obj.mean(0)
            + np.r_[rng.uniform(-1, 1, 2) + [1.6, 0], rng.uniform(9, 13)]
        )
        rr, tr = cv2.composeRT(rvec, tvec, r_true, t_true)[:2]
        cl.append(cv2.projectPoints(obj, rvec, tvec, kl, dl)[0][:, 0])
        cr.append(cv2.projectPoints(obj, rr, tr, kr, dr)[0][:, 0])
    ours = stereo_calibration.calibrate_views(obj, np.stack(cl), np.stack(cr), SIZE)
    np.testing.assert_allclose(ours.rvec, r_true, atol=1e-8)
    np.testing.assert_allclose(ours.T, t_true, atol=1e-7)
    np.testing.assert_allclose(ours.intrinsics_right, ir, rtol=1e-6, atol=1e-8)
    assert ours.rms < 1e-6


def test_mismatched_and_too_few_views_raise():
    obj = BOARD.object_points()
    with pytest.raises(ValueError, match="do not match"):
        stereo_calibration.calibrate_views(obj, np.zeros((4, 54, 2)), np.zeros((3, 54, 2)), SIZE)
    with pytest.raises(ValueError, match="at least 3 views"):
        stereo_calibration.calibrate_views(obj, np.zeros((2, 54, 2)), np.zeros((2, 54, 2)), SIZE)


def _synthetic_pairs(t_true, *, noise, seed=0):
    """13 views of BOARD by a synthetic pair with the left -> right translation t_true (board
    units) and Gaussian corner noise (px): (corners_left, corners_right) (13, 54, 2)."""
    rng = np.random.default_rng(seed)
    k = np.array([[540.0, 0, 331.0], [0, 530.0, 246.0], [0, 0, 1]])
    obj = BOARD.object_points()
    cl, cr = [], []
    for _ in range(13):
        rvec = np.r_[rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.3, 0.3)]
        tvec = (-cv2.Rodrigues(rvec)[0] @ obj.mean(0)
                + np.r_[rng.uniform(-1, 1, 2) + [1.6, 0], rng.uniform(9, 13)])
        rr, tr = cv2.composeRT(rvec, tvec, np.array([0.01, -0.03, 0.02]), t_true)[:2]
        cl.append(cv2.projectPoints(obj, rvec, tvec, k, np.zeros(5))[0][:, 0])
        cr.append(cv2.projectPoints(obj, rr, tr, k, np.zeros(5))[0][:, 0])
    cl, cr = np.stack(cl), np.stack(cr)
    return cl + rng.normal(0, noise, cl.shape), cr + rng.normal(0, noise, cr.shape)


def test_same_images_for_both_cameras_are_refused(shared_pairs):
    cl, cr = shared_pairs
    obj = BOARD.object_points()
    with pytest.raises(ValueError, match=r"same in 13 of 13 pairs \(pair 1, pair 2"):
        stereo_calibration.calibrate_views(obj, cl, cl, SIZE)
    # one pair of the real set swapped for its left image: that pair is named
    mixed = cr.copy()
    mixed[4] = cl[4]
    with pytest.raises(ValueError, match=r"same in 1 of 13 pairs \(l05 / l05\)"):
        stereo_calibration.calibrate_views(obj, cl, mixed, SIZE,
                                           names=[f"l{i + 1:02d} / l{i + 1:02d}"
                                                  for i in range(13)])


def test_short_baseline_is_refused_the_same_views_apart_are_not():
    """0.3 px corner noise per axis (RMS about 0.42 px per point), boards 9-13 units away,
    f = 535 px: a baseline of 0.01 units gives a disparity of about 0.5 px, a depth error of
    about 0.8 of the distance (refused); 3.3 units give about 0.003 (accepted)."""
    obj = BOARD.object_points()
    apart = stereo_calibration.calibrate_views(
        obj, *_synthetic_pairs(np.array([-3.3, 0.05, 0.1]), noise=0.3), SIZE)
    assert abs(np.linalg.norm(apart.T) - 3.3) < 0.05
    with pytest.raises(ValueError, match=r"degenerate stereo pair: the baseline \|T\| = 0\.01"):
        stereo_calibration.calibrate_views(
            obj, *_synthetic_pairs(np.array([-0.01, 0.0, 0.0]), noise=0.3), SIZE)


def test_a_rotation_that_is_not_one_is_refused(shared_pairs):
    cl, cr = shared_pairs
    obj = BOARD.object_points()
    ours = stereo_calibration.calibrate_views(obj, cl, cr, SIZE)
    stereo_calibration.check_rig(ours, obj)  # the real pair passes
    for r in (ours.R @ np.diag([1.0, 1.0, -1.0]), 1.001 * ours.R, np.full((3, 3), np.nan)):
        with pytest.raises(ValueError, match="not a rotation|not finite"):
            stereo_calibration.check_rig(ours._replace(R=r), obj)
    with pytest.raises(ValueError, match="baseline"):
        stereo_calibration.check_rig(ours._replace(T=np.zeros(3)), obj)
