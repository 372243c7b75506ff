"""Rotations: cv2.Rodrigues, the omega-phi-kappa matrix of eq. 3.19, round trips, gradients."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from jvtrack.calibration import rotation as _rotation


class rotation:  # jitted once per module: eager dispatch of every op is slow on a busy CPU
    skew = jax.jit(_rotation.skew)
    rodrigues_to_matrix = jax.jit(_rotation.rodrigues_to_matrix)
    matrix_to_rodrigues = jax.jit(_rotation.matrix_to_rodrigues)
    opk_to_matrix = jax.jit(_rotation.opk_to_matrix)
    matrix_to_opk = jax.jit(_rotation.matrix_to_opk)
    opk_to_rodrigues = jax.jit(_rotation.opk_to_rodrigues)
    rodrigues_to_opk = jax.jit(_rotation.rodrigues_to_opk)
    opk_to_opencv = jax.jit(_rotation.opk_to_opencv)
    opencv_to_opk = jax.jit(_rotation.opencv_to_opk)
    nearest_rotation = jax.jit(_rotation.nearest_rotation)
    rodrigues_left_jacobian = jax.jit(_rotation.rodrigues_left_jacobian)


pytestmark = pytest.mark.usefixtures("float64")


def _rvecs():
    rng = np.random.default_rng(0)
    generic = rng.normal(size=(40, 3))
    axes = rng.normal(size=(40, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    near_pi = axes[:20] * (np.pi - 10.0 ** rng.uniform(-4, -0.5, size=(20, 1)))
    tiny = axes[20:] * 10.0 ** rng.uniform(-9, -2, size=(20, 1))
    return np.concatenate([generic, near_pi, tiny, np.zeros((1, 3))])


def test_rodrigues_matches_cv2_both_ways():
    rv = _rvecs()
    ours = np.asarray(rotation.rodrigues_to_matrix(jnp.asarray(rv)))
    ref = np.stack([cv2.Rodrigues(r)[0] for r in rv])
    np.testing.assert_allclose(ours, ref, atol=1e-14)
    back = np.asarray(rotation.matrix_to_rodrigues(jnp.asarray(ref)))
    ref_back = np.stack([cv2.Rodrigues(m)[0].ravel() for m in ref])
    # cv2 returns 0 below sin(t) = 1e-5; ours keeps the exact small angle.
    big = np.linalg.norm(rv, axis=1) > 1e-5
    np.testing.assert_allclose(back[big], ref_back[big], atol=1e-9)
    np.testing.assert_allclose(back[~big], ref_back[~big], atol=1e-5)
    np.testing.assert_allclose(back, rv, atol=1e-9)  # round trip, angles < pi


def test_matrix_to_rodrigues_very_near_pi_round_trips():
    # Within sin(t) < 1e-5 of pi cv2 picks the axis sign with x >= 0; ours round-trips.
    axis = np.array([-0.6, 0.64, 0.48])
    rv = axis * (np.pi - 1e-7)
    back = rotation.matrix_to_rodrigues(rotation.rodrigues_to_matrix(jnp.asarray(rv)))
    np.testing.assert_allclose(np.asarray(back), rv, atol=1e-7)


def test_gradients_finite_at_zero_rotation():
    g = jax.jit(
        jax.grad(
            lambda r: jnp.sum(_rotation.rodrigues_to_matrix(r) * jnp.arange(9.0).reshape(3, 3))
        )
    )
    grad = np.asarray(g(jnp.zeros(3)))
    assert np.all(np.isfinite(grad))
    # d/dr of sum(W * (I + [r]x)) = vee(W - W^T)
    w = np.arange(9.0).reshape(3, 3)
    np.testing.assert_allclose(grad, [w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])
    g2 = jax.jit(jax.jacrev(_rotation.matrix_to_rodrigues))(jnp.eye(3))
    assert np.all(np.isfinite(np.asarray(g2)))
    check_grads(rotation.rodrigues_to_matrix, (jnp.zeros(3),), order=1, modes=("rev",))
    check_grads(
        rotation.rodrigues_to_matrix, (jnp.array([0.3, -1.2, 0.5]),), order=1, modes=("rev",)
    )
    check_grads(
        rotation.matrix_to_rodrigues,
        (rotation.rodrigues_to_matrix(jnp.array([0.3, -1.2, 0.5])),),
        order=1,
        modes=("rev",),
    )


@jax.jit
def _rotated_point_jacobian(rvec, point):
    return jax.jacfwd(lambda r: _rotation.rodrigues_to_matrix(r) @ point)(rvec)


def test_left_jacobian_is_the_derivative_of_a_rotated_point():
    """d(R(r) X)/dr = -skew(R X) J_l(r) against autodiff of the Rodrigues formula, on generic,
    near-pi, tiny (both series branches) and zero rotations."""
    rvecs = np.concatenate([_rvecs(), [[0.05, -0.03, 0.06], [0.0, 0.0999, 0.0]]])
    point = np.array([0.7, -1.3, 2.1])
    left = np.asarray(rotation.rodrigues_left_jacobian(jnp.asarray(rvecs)))
    rotated = np.asarray(rotation.rodrigues_to_matrix(jnp.asarray(rvecs))) @ point
    ours = -np.asarray(rotation.skew(jnp.asarray(rotated))) @ left
    want = np.stack([np.asarray(_rotated_point_jacobian(jnp.asarray(r), point)) for r in rvecs])
    np.testing.assert_allclose(ours, want, rtol=0, atol=1e-12)
    # the transposed Jacobian (right Jacobian, J_l(-r)) differs: the test can tell them apart
    wrong = -np.asarray(rotation.skew(jnp.asarray(rotated))) @ np.swapaxes(left, 1, 2)
    assert np.max(np.abs(wrong[:40] - want[:40])) > 0.1


def test_opk_matrix_is_the_printed_expansion_and_rz_ry_rx():
    w, p, k = 0.3, -0.4, 1.1
    m = np.asarray(rotation.opk_to_matrix(jnp.array([w, p, k])))
    so, co, sp, cp, sk, ck = np.sin(w), np.cos(w), np.sin(p), np.cos(p), np.sin(k), np.cos(k)
    printed = np.array(
        [
            [cp * ck, so * sp * ck + co * sk, -co * sp * ck + so * sk],
            [-cp * sk, -so * sp * sk + co * ck, co * sp * sk + so * ck],
            [sp, -so * cp, co * cp],
        ]
    )
    rx = np.array([[1, 0, 0], [0, co, so], [0, -so, co]])
    ry = np.array([[cp, 0, -sp], [0, 1, 0], [sp, 0, cp]])
    rz = np.array([[ck, sk, 0], [-sk, ck, 0], [0, 0, 1]])
    np.testing.assert_allclose(m, printed, atol=1e-15)
    np.testing.assert_allclose(m, rz @ ry @ rx, atol=1e-15)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-15)


def test_opk_round_trips_and_opencv_conversion():
    rng = np.random.default_rng(1)
    opk = np.c_[rng.uniform(-3, 3, 30), rng.uniform(-1.5, 1.5, 30), rng.uniform(-3, 3, 30)]
    back = np.asarray(rotation.matrix_to_opk(rotation.opk_to_matrix(jnp.asarray(opk))))
    np.testing.assert_allclose(back, opk, atol=1e-12)
    rv = np.asarray(rotation.opk_to_rodrigues(jnp.asarray(opk)))
    np.testing.assert_allclose(
        np.asarray(rotation.rodrigues_to_opk(jnp.asarray(rv))), opk, atol=1e-10
    )
    center = rng.normal(size=(30, 3)) * 10
    r, t = rotation.opk_to_opencv(jnp.asarray(opk), jnp.asarray(center))
    opk2, center2 = rotation.opencv_to_opk(r, t)
    np.testing.assert_allclose(np.asarray(opk2), opk, atol=1e-10)
    np.testing.assert_allclose(np.asarray(center2), center, atol=1e-10)
    # The projection center maps to the OpenCV camera origin.
    origin = np.einsum("nij,nj->ni", np.asarray(r), center) + np.asarray(t)
    np.testing.assert_allclose(origin, 0.0, atol=1e-12)


def test_nearest_rotation_jit_and_broadcast():
    rng = np.random.default_rng(2)
    rv = rng.normal(size=(5, 3))
    r = rotation.rodrigues_to_matrix(jnp.asarray(rv))
    noisy = r + 1e-3 * rng.normal(size=(5, 3, 3))
    fixed = np.asarray(rotation.nearest_rotation(noisy))
    np.testing.assert_allclose(np.linalg.det(fixed), 1.0, atol=1e-12)
    np.testing.assert_allclose(fixed, np.asarray(r), atol=5e-3)
    mirrored = np.asarray(rotation.nearest_rotation(-jnp.eye(3)))
    np.testing.assert_allclose(np.linalg.det(mirrored), 1.0, atol=1e-12)
    loop = np.stack([np.asarray(rotation.rodrigues_to_matrix(jnp.asarray(v))) for v in rv])
    np.testing.assert_allclose(loop, np.asarray(r), atol=1e-15)


def test_float32_input_stays_float32():
    with jax.enable_x64(False):
        r = rotation.rodrigues_to_matrix(jnp.ones(3, jnp.float32))
    assert r.dtype == jnp.float32
