"""Triangulation: DLT + LM against cv2.triangulatePoints and ground truth."""

import cv2
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.calibration import camera, epipolar, triangulation

K = [
    np.array([[810.0, 0, 347.0], [0, 790.0, 231.0], [0, 0, 1]]),
    np.array([[800.0, 0, 330.0], [0, 805.0, 250.0], [0, 0, 1]]),
    np.array([[790.0, 0, 320.0], [0, 795.0, 240.0], [0, 0, 1]]),
]
D = [
    np.array([-0.28, 0.11, 0.0013, -0.0021, -0.03]),
    np.array([-0.2, 0.05, -0.001, 0.002, 0.0]),
    np.zeros(5),
]
RV = np.array([[0.0, 0, 0], [0.02, -0.1, 0.03], [-0.05, 0.2, 0.0]])
TV = np.array([[0.0, 0, 0], [-3.3, 0.1, 0.05], [3.0, -0.2, 0.4]])


pytestmark = pytest.mark.usefixtures("float64")


def _scene(noise, seed, n=25):
    rng = np.random.default_rng(seed)
    pts = np.c_[rng.uniform(-2, 2, (n, 2)), rng.uniform(8, 15, n)]
    uv = np.stack([cv2.projectPoints(pts, RV[i], TV[i], K[i], D[i])[0][:, 0] for i in range(3)])
    return pts, uv + noise * rng.normal(size=uv.shape)


def _cams():
    return jnp.asarray(np.stack([camera.from_opencv(K[i], D[i]) for i in range(3)]))


def test_noise_free_points_are_recovered_in_three_views():
    pts, uv = _scene(0.0, 0)
    visible = jnp.ones(uv.shape[:2], bool)  # explicit: the same compiled function as below
    tri = triangulation.triangulate(
        jnp.asarray(uv), _cams(), jnp.asarray(RV), jnp.asarray(TV), visible=visible
    )
    np.testing.assert_allclose(np.asarray(tri.points), pts, atol=1e-9)
    assert bool(jnp.all(tri.converged)) and float(jnp.max(tri.rms)) < 1e-9


def test_two_views_match_cv2_and_refinement_lowers_error():
    pts, uv = _scene(0.5, 1)
    cams = _cams()
    # Two views: the third is masked out (same compiled function as the other tests).
    visible = jnp.asarray(np.r_[np.ones((2, 25), bool), np.zeros((1, 25), bool)])
    tri = triangulation.triangulate(
        jnp.asarray(uv), cams, jnp.asarray(RV), jnp.asarray(TV), visible=visible
    )
    # cv2.triangulatePoints (DLT) on undistorted pixels and P = K [R | t].
    und = [np.asarray(epipolar.undistorted_pixels(jnp.asarray(uv[i]), cams[i])) for i in range(2)]
    p = [K[i] @ np.c_[cv2.Rodrigues(RV[i])[0], TV[i]] for i in range(2)]
    x = cv2.triangulatePoints(p[0], p[1], und[0].T, und[1].T)
    ref = (x[:3] / x[3]).T
    err_ours = np.linalg.norm(np.asarray(tri.points) - pts, axis=1)
    err_dlt = np.linalg.norm(np.asarray(tri.linear) - pts, axis=1)
    # Our DLT normalizes differently from cv2's, so the linear points agree only roughly.
    assert np.median(np.linalg.norm(np.asarray(tri.linear) - ref, axis=1)) < 0.05 * np.median(
        err_dlt
    )
    assert np.mean(err_ours) <= np.mean(err_dlt)
    # LM minimizes reprojection error: never worse than the cv2 DLT point.
    proj = lambda X, i: cv2.projectPoints(X, RV[i], TV[i], K[i], D[i])[0][:, 0]
    sse = lambda X: sum(np.sum((proj(X, i) - uv[i]) ** 2, axis=1) for i in range(2))
    assert np.all(sse(np.asarray(tri.points)) <= sse(ref) + 1e-9)


def test_visibility_mask_ignores_a_view():
    pts, uv = _scene(0.0, 2)
    uv = uv.copy()
    uv[2, :3] += 40.0  # view 2 is wrong for the first three points...
    visible = np.ones(uv.shape[:2], bool)
    visible[2, :3] = False  # ...and marked unseen
    tri = triangulation.triangulate(
        jnp.asarray(uv), _cams(), jnp.asarray(RV), jnp.asarray(TV), visible=jnp.asarray(visible)
    )
    np.testing.assert_allclose(np.asarray(tri.points), pts, atol=1e-8)


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="triangulate"):
        triangulation.triangulate(
            jnp.zeros((1, 4, 2)), jnp.ones((1, 9)), jnp.zeros((1, 3)), jnp.zeros((1, 3))
        )
