"""The single-jit stereo calibration (``stereo_calibration.calibrate``: both mono calibrations,
the initial relative pose and the joint LM in one jitted function) under ``jax.vmap`` and
``jax.grad``, on small synthetic stereo problems (no shared data)."""
import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.calibration import camera, chessboard, stereo_calibration

BOARD = chessboard.Board(5, 4, 1.0)
SIZE = (640, 480)
LEFT = np.array([540.0, 530.0, 331.0, 246.0, -0.25, 0.08, 0.001, -0.0015, -0.01])
RIGHT = np.array([545.0, 541.0, 318.0, 238.0, -0.2, 0.05, -0.001, 0.002, 0.0])
R_TRUE = np.array([0.02, -0.2, 0.01])
T_TRUE = np.array([-3.0, 0.1, 0.3])

pytestmark = pytest.mark.usefixtures("float64")


def _pixels(points_cam, intrinsics):
    k, d = (np.asarray(a) for a in camera.to_opencv(intrinsics))
    return cv2.projectPoints(points_cam, np.zeros(3), np.zeros(3), k, d)[0][:, 0]


def _problem(seed, noise=0.1, views=6):
    rng = np.random.default_rng(seed)
    obj = BOARD.object_points()
    rot_lr = cv2.Rodrigues(R_TRUE)[0]
    cl, cr = [], []
    for _ in range(views):
        rot = cv2.Rodrigues(np.r_[rng.uniform(-0.6, 0.6, 2), rng.uniform(-0.3, 0.3)])[0]
        x = (rot @ (obj - obj.mean(0)).T).T + np.r_[rng.uniform(-0.5, 0.5, 2) + [1.5, 0],
                                                     rng.uniform(7, 9)]
        cl.append(_pixels(x, LEFT) + noise * rng.normal(size=(len(obj), 2)))
        cr.append(_pixels(x @ rot_lr.T + T_TRUE, RIGHT) + noise * rng.normal(size=(len(obj), 2)))
    return np.stack(cl), np.stack(cr)


def test_vmap_over_stereo_problems_matches_one_by_one():
    obj = jnp.asarray(BOARD.object_points())
    size = jnp.asarray(SIZE, dtype=float)
    problems = [_problem(seed) for seed in (1, 2)]
    cl = jnp.asarray(np.stack([p[0] for p in problems]))
    cr = jnp.asarray(np.stack([p[1] for p in problems]))
    batched = jax.jit(jax.vmap(stereo_calibration.calibrate, in_axes=(None, 0, 0, None)))(
        obj, cl, cr, size)
    for i, (left, right) in enumerate(problems):
        single = stereo_calibration.calibrate_views(BOARD.object_points(), left, right, SIZE)
        np.testing.assert_allclose(np.asarray(batched.T[i]), single.T, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(np.asarray(batched.R[i]), single.R, atol=1e-8)
        np.testing.assert_allclose(np.asarray(batched.T[i]), T_TRUE, atol=0.05)
        assert bool(batched.converged[i])


def test_grad_through_single_jit_stereo():
    obj = jnp.asarray(BOARD.object_points())
    size = jnp.asarray(SIZE, dtype=float)
    left, right = (jnp.asarray(a) for a in _problem(3))

    def baseline_x(corners_left):
        return stereo_calibration.calibrate(obj, corners_left, right, size).T[0]

    grad = jax.grad(baseline_x)(left)
    assert grad.shape == left.shape and bool(jnp.all(jnp.isfinite(grad)))
    eps = 1e-3
    for view, corner, axis in ((0, 3, 0), (4, 17, 1)):
        bump = jnp.zeros_like(left).at[view, corner, axis].set(eps)
        fd = (baseline_x(left + bump) - baseline_x(left - bump)) / (2 * eps)
        np.testing.assert_allclose(float(grad[view, corner, axis]), float(fd), rtol=2e-3,
                                   atol=1e-7)
    assert float(jnp.max(jnp.abs(grad))) > 1e-4
