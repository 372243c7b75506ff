"""Camera model against cv2.projectPoints / cv2.undistortPoints on asymmetric fixtures."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from jvtrack.calibration import camera, rotation

# fx != fy, cx != cy, off-center principal point, strong radial + tangential distortion.
K = np.array([[812.5, 0.0, 347.25], [0.0, 790.0, 231.5], [0.0, 0.0, 1.0]])
DIST = np.array([-0.28, 0.11, 0.0013, -0.0021, -0.03])
RVEC = np.array([0.1, -0.2, 0.05])
TVEC = np.array([0.3, -0.1, 0.5])

project = jax.jit(camera.project)
undistort_points = jax.jit(camera.undistort_points)
distort = jax.jit(camera.distort)
collinearity = jax.jit(camera.collinearity)
project_cameras = jax.jit(camera.project_cameras)


pytestmark = pytest.mark.usefixtures("float64")


def _points(n=60, seed=0):
    rng = np.random.default_rng(seed)
    # Off axis: x in [-1, 1.3], y in [-0.9, 0.6] at depth 3..6 (up to ~20 degrees off axis).
    return np.c_[rng.uniform(-1.0, 1.3, n), rng.uniform(-0.9, 0.6, n), rng.uniform(3, 6, n)]


def test_opencv_conversion_round_trip_and_errors():
    intr = camera.from_opencv(K, DIST)
    np.testing.assert_array_equal(intr, [812.5, 790.0, 347.25, 231.5, *DIST])
    k, d = camera.to_opencv(jnp.asarray(intr))
    np.testing.assert_array_equal(np.asarray(k), K)
    np.testing.assert_array_equal(np.asarray(d), DIST)
    np.testing.assert_array_equal(camera.from_opencv(K, DIST[:4])[4:], [*DIST[:4], 0.0])
    with pytest.raises(ValueError, match="dist"):
        camera.from_opencv(K, np.zeros(8))
    with pytest.raises(ValueError, match="camera_matrix"):
        camera.from_opencv(np.eye(2), DIST)
    skewed = K.copy()
    skewed[0, 1] = 1.0
    with pytest.raises(ValueError, match="skew"):
        camera.from_opencv(skewed, DIST)


def test_project_matches_cv2():
    pts = _points()
    intr = jnp.asarray(camera.from_opencv(K, DIST))
    ours = np.asarray(project(jnp.asarray(pts), jnp.asarray(RVEC), jnp.asarray(TVEC), intr))
    ref = cv2.projectPoints(pts, RVEC, TVEC, K, DIST)[0][:, 0]
    np.testing.assert_allclose(ours, ref, atol=1e-9)
    eager = np.asarray(camera.project(jnp.asarray(pts), jnp.asarray(RVEC), jnp.asarray(TVEC), intr))
    np.testing.assert_allclose(eager, ours, atol=1e-12)


def test_undistort_matches_cv2_and_inverts_distort():
    pts = _points(seed=1)
    uv = cv2.projectPoints(pts, RVEC, TVEC, K, DIST)[0][:, 0]
    intr = jnp.asarray(camera.from_opencv(K, DIST))
    ours = np.asarray(undistort_points(jnp.asarray(uv), intr))
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    ref = cv2.undistortPoints(uv[:, None], K, DIST, None, None, None, criteria)[:, 0]
    np.testing.assert_allclose(ours, ref, atol=1e-10)
    cam = pts @ cv2.Rodrigues(RVEC)[0].T + TVEC
    np.testing.assert_allclose(ours, cam[:, :2] / cam[:, 2:], atol=1e-12)
    redistorted = np.asarray(distort(jnp.asarray(ours), intr[4:]))
    np.testing.assert_allclose(redistorted * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]], uv, atol=1e-9)


def test_collinearity_equals_opencv_projection():
    rng = np.random.default_rng(2)
    pts = np.c_[rng.uniform(-1, 1, (20, 2)), rng.uniform(-0.5, 0.5, 20)]  # a table-top scene
    opk = jnp.array([0.2, -0.1, 0.3])
    center = jnp.array([0.5, 0.2, 4.0])  # above the scene, looking down (-z of the photo frame)
    focal, principal = jnp.array([812.5, 790.0]), jnp.array([347.25, 231.5])
    photo = collinearity(jnp.asarray(pts), opk, center, focal=focal, principal=principal)
    pixel = np.asarray(camera.photo_to_pixel(photo, principal))
    r, t = rotation.opk_to_opencv(opk, center)
    assert np.all(
        np.asarray(camera.transform(jnp.asarray(pts), rotation.matrix_to_rodrigues(r), t))[:, 2] > 0
    )
    ref = cv2.projectPoints(pts, cv2.Rodrigues(np.asarray(r))[0], np.asarray(t), K, np.zeros(5))[0][
        :, 0
    ]
    np.testing.assert_allclose(pixel, ref, atol=1e-9)
    # 3.20 written out for the first point.
    m = np.asarray(rotation.opk_to_matrix(opk))
    d = pts[0] - np.asarray(center)
    r_, s_, q_ = m @ d
    np.testing.assert_allclose(
        np.asarray(photo)[0], [347.25 - 812.5 * r_ / q_, 231.5 - 790.0 * s_ / q_]
    )


def test_project_cameras_vmap_equals_loop():
    pts = jnp.asarray(_points(10, seed=3))
    rng = np.random.default_rng(3)
    rvecs = jnp.asarray(rng.normal(scale=0.1, size=(4, 3)))
    tvecs = jnp.asarray(rng.normal(scale=0.1, size=(4, 3)))
    intr = jnp.asarray(
        np.stack([camera.from_opencv(K * [[1 + 0.01 * i], [1], [1]], DIST) for i in range(4)])
    )
    batched = np.asarray(project_cameras(pts, rvecs, tvecs, intr))
    loop = np.stack([np.asarray(project(pts, rvecs[i], tvecs[i], intr[i])) for i in range(4)])
    np.testing.assert_allclose(batched, loop, atol=1e-12)


def test_gradients_of_projection():
    pts = jnp.asarray(_points(6, seed=4))
    intr = jnp.asarray(camera.from_opencv(K, DIST))
    f = jax.jit(lambda i, r: camera.project(pts, r, jnp.asarray(TVEC), i))
    check_grads(f, (intr, jnp.zeros(3)), order=1, modes=("rev",))
    und = jax.jit(lambda uv: camera.undistort_points(uv, intr))
    uv = project(pts, jnp.asarray(RVEC), jnp.asarray(TVEC), intr)
    check_grads(und, (uv,), order=1, modes=("rev",))
