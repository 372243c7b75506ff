"""Epipolar geometry and rectification against cv2 (stereoRectify, initUndistortRectifyMap,
computeCorrespondEpilines, undistortPoints with R and P)."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.calibration import camera, epipolar

K1 = np.array([[810.0, 0, 347.0], [0, 790.0, 231.0], [0, 0, 1]])
D1 = np.array([-0.28, 0.11, 0.0013, -0.0021, -0.03])
K2 = np.array([[800.0, 0, 330.0], [0, 805.0, 250.0], [0, 0, 1]])
D2 = np.array([-0.2, 0.05, -0.001, 0.002, 0.0])
RVEC = np.array([0.02, -0.1, 0.03])
T = np.array([-3.3, 0.1, 0.05])
SIZE = (64, 48)  # small maps keep the test fast; the geometry is size independent

rectify = jax.jit(epipolar.rectify)
rectify_points = jax.jit(epipolar.rectify_points)
rectify_map = jax.jit(epipolar.rectify_map, static_argnames="image_size")
fundamental = jax.jit(epipolar.fundamental)
undistorted_pixels = jax.jit(epipolar.undistorted_pixels)
epipolar_lines = jax.jit(epipolar.epipolar_lines)
symmetric_distance = jax.jit(epipolar.symmetric_epipolar_distance)


pytestmark = pytest.mark.usefixtures("float64")


@pytest.fixture(scope="module")
def rig():
    with jax.enable_x64(True):
        rng = np.random.default_rng(0)
        pts = np.c_[rng.uniform(-2, 2, (30, 2)), rng.uniform(8, 15, 30)]
        ul = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K1, D1)[0][:, 0]
        ur = cv2.projectPoints(pts, RVEC, T, K2, D2)[0][:, 0]
        return dict(
            il=jnp.asarray(camera.from_opencv(K1, D1)),
            ir=jnp.asarray(camera.from_opencv(K2, D2)),
            R=jnp.asarray(cv2.Rodrigues(RVEC)[0]),
            T=jnp.asarray(T),
            ul=jnp.asarray(ul),
            ur=jnp.asarray(ur),
        )


def test_rectifying_rotations_match_cv2(rig):
    rec = rectify(rig["il"], rig["ir"], rig["R"], rig["T"], jnp.array(SIZE, dtype=float))
    r1, r2, *_ = cv2.stereoRectify(
        K1, D1, K2, D2, (640, 480), cv2.Rodrigues(RVEC)[0], T.reshape(3, 1)
    )
    np.testing.assert_allclose(np.asarray(rec.R1), r1, atol=1e-12)
    np.testing.assert_allclose(np.asarray(rec.R2), r2, atol=1e-12)
    # Rectified correspondences share their row; points match cv2.undistortPoints(.., R, P).
    pl = np.asarray(rectify_points(rig["ul"], rig["il"], rec.R1, rec.P1))
    pr = np.asarray(rectify_points(rig["ur"], rig["ir"], rec.R2, rec.P2))
    np.testing.assert_allclose(pl[:, 1], pr[:, 1], atol=1e-9)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    ref = cv2.undistortPoints(
        np.asarray(rig["ul"])[:, None],
        K1,
        D1,
        None,
        np.asarray(rec.R1),
        np.asarray(rec.P1),
        criteria,
    )[:, 0]
    np.testing.assert_allclose(pl, ref, atol=1e-8)


def test_rectify_map_matches_cv2(rig):
    rec = rectify(rig["il"], rig["ir"], rig["R"], rig["T"], jnp.array(SIZE, dtype=float))
    mx, my = rectify_map(rig["il"], rec.R1, rec.P1, image_size=SIZE)
    rx, ry = cv2.initUndistortRectifyMap(
        K1, D1, np.asarray(rec.R1), np.asarray(rec.P1), SIZE, cv2.CV_32FC1
    )
    np.testing.assert_allclose(np.asarray(mx), rx, atol=2e-3)  # cv2's maps are float32
    np.testing.assert_allclose(np.asarray(my), ry, atol=2e-3)


def test_fundamental_lines_and_distances(rig):
    f = fundamental(rig["il"], rig["ir"], rig["R"], rig["T"])
    ul = undistorted_pixels(rig["ul"], rig["il"])
    ur = undistorted_pixels(rig["ur"], rig["ir"])
    lines = np.asarray(epipolar_lines(ul, f))
    ref = cv2.computeCorrespondEpilines(np.asarray(ul)[:, None], 1, np.asarray(f))[:, 0]
    np.testing.assert_allclose(lines, ref, atol=1e-9)
    assert float(jnp.max(symmetric_distance(ul, ur, f))) < 1e-8
    # Against the 8-point estimate on the same noise-free correspondences (F up to scale).
    f8, _ = cv2.findFundamentalMat(np.asarray(ul), np.asarray(ur), cv2.FM_8POINT)
    np.testing.assert_allclose(f8 / f8[2, 2], np.asarray(f), rtol=1e-5, atol=1e-9)
    # A point moved 3 px off its epipolar line is 3 px away from it.
    shifted = ur + 3.0 * jnp.asarray(lines[:, :2])
    d = epipolar.point_line_distance(shifted, jnp.asarray(lines))
    np.testing.assert_allclose(np.asarray(d), 3.0, atol=1e-8)
    e = np.asarray(epipolar.essential(rig["R"], rig["T"]))
    np.testing.assert_allclose(np.linalg.svd(e)[1][2], 0.0, atol=1e-12)
