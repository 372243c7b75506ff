"""Conventions and uncertainty of the calibrations, on synthetic views only (no shared data):
stereo's R, T map left-camera points to right-camera points (X_right = R X_left + T), and the
mono covariance of the intrinsics matches the spread of a Monte Carlo over pixel noise."""
import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.calibration import camera, chessboard, mono, stereo_calibration

BOARD = chessboard.Board(9, 6, 1.0)
SIZE = (640, 480)
LEFT = np.array([540.0, 530.0, 331.0, 246.0, -0.25, 0.08, 0.001, -0.0015, -0.01])
RIGHT = np.array([545.0, 541.0, 318.0, 238.0, -0.2, 0.05, -0.001, 0.002, 0.0])

pytestmark = pytest.mark.usefixtures("float64")


def _pixels(points_cam, intrinsics):
    """cv2.projectPoints of camera-frame points (N, 3) with an identity pose."""
    k, d = (np.asarray(a) for a in camera.to_opencv(intrinsics))
    return cv2.projectPoints(points_cam, np.zeros(3), np.zeros(3), k, d)[0][:, 0]


def _board_poses(rng, num_views):
    center = BOARD.object_points().mean(axis=0)
    poses = []
    for _ in range(num_views):
        rvec = np.r_[rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.3, 0.3)]
        rot = cv2.Rodrigues(rvec)[0]
        poses.append((rot, -rot @ center + np.r_[rng.uniform(-1, 1, 2) + [1.5, 0],
                                                rng.uniform(9, 13)]))
    return poses


def test_stereo_R_T_map_left_points_to_right_points():
    # a rotation of 0.25 rad: R and R^T differ by far more than any tolerance below
    r_true = cv2.Rodrigues(np.array([0.05, -0.25, 0.03]))[0]
    t_true = np.array([-3.0, 0.1, 0.4])
    obj = BOARD.object_points()
    poses = _board_poses(np.random.default_rng(7), 13)
    left = [(rot @ obj.T).T + t for rot, t in poses]  # board corners in the left frame
    right = [x @ r_true.T + t_true for x in left]  # X_right = R X_left + T
    cl = np.stack([_pixels(x, LEFT) for x in left])
    cr = np.stack([_pixels(x, RIGHT) for x in right])
    ours = stereo_calibration.calibrate_views(obj, cl, cr, SIZE)
    assert ours.rms < 1e-6
    # the returned R, T applied to the returned left-frame board points give the right frame
    for i, x_true in enumerate(right):
        rot_i = cv2.Rodrigues(np.asarray(ours.rvecs[i]))[0]
        x_left = obj @ rot_i.T + np.asarray(ours.tvecs[i])
        np.testing.assert_allclose(x_left @ np.asarray(ours.R).T + np.asarray(ours.T), x_true,
                                   atol=1e-6)
    np.testing.assert_allclose(ours.R, r_true, atol=1e-8)
    np.testing.assert_allclose(ours.T, t_true, atol=1e-7)
    np.testing.assert_allclose(ours.R, cv2.Rodrigues(np.asarray(ours.rvec))[0], atol=1e-12)


SMALL = chessboard.Board(6, 5, 1.0)
NOISE_PX = 0.3  # not 1: dropping the residual variance from the covariance must show
TRIALS = 160


def test_mono_covariance_matches_monte_carlo():
    """std of fx, fy, cx, cy over TRIALS noise draws on fixed views vs sqrt(diag(covariance))
    (the mean over the trials); 160 trials measure a std to about 6%."""
    rng = np.random.default_rng(11)
    obj = SMALL.object_points()
    center = obj.mean(axis=0)
    clean = []
    for _ in range(8):
        rvec = np.r_[rng.uniform(-0.6, 0.6, 2), rng.uniform(-0.3, 0.3)]
        rot = cv2.Rodrigues(rvec)[0]
        x = (rot @ (obj - center).T).T + np.r_[rng.uniform(-1, 1, 2), rng.uniform(7, 10)]
        clean.append(_pixels(x, LEFT))
    clean = np.stack(clean)
    corners = clean + NOISE_PX * rng.normal(size=(TRIALS,) + clean.shape)
    calibrate = jax.jit(jax.vmap(mono.calibrate, in_axes=(None, 0, None)))
    out = calibrate(jnp.asarray(obj), jnp.asarray(corners), jnp.asarray(SIZE, dtype=float))
    assert bool(np.all(out.converged))
    empirical = np.std(np.asarray(out.intrinsics[:, :4]), axis=0, ddof=1)
    predicted = np.sqrt(np.mean(np.diagonal(np.asarray(out.covariance), axis1=1, axis2=2),
                                axis=0))[:4]
    np.testing.assert_allclose(predicted / empirical, 1.0, atol=0.2)
    # RMS per point (x and y, as cv2): NOISE_PX * sqrt(2 (m - n) / m), m residuals, n unknowns
    m, n = corners[0].size, 9 + 6 * len(clean)
    assert float(np.mean(np.asarray(out.rms))) == pytest.approx(
        NOISE_PX * np.sqrt(2 * (m - n) / m), rel=0.05)
