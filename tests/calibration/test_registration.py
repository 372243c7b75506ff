"""Registration (7.3.1): camera pose from ground control points vs cv2.solvePnP; rigid and
similarity transforms between frames."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.calibration import camera, registration, rotation

K = np.array([[810.0, 0, 347.0], [0, 790.0, 231.0], [0, 0, 1]])
D = np.array([-0.28, 0.11, 0.0013, -0.0021, -0.03])
OPK = np.array([0.1, -0.05, 0.3])  # camera above the table, looking down
CENTER = np.array([25.0, 20.0, 80.0])  # cm


pytestmark = pytest.mark.usefixtures("float64")


def _observe(world, noise, seed):
    with jax.enable_x64(True):
        r, t = rotation.opk_to_opencv(jnp.asarray(OPK), jnp.asarray(CENTER))
    rvec = cv2.Rodrigues(np.asarray(r))[0]
    uv = cv2.projectPoints(world, rvec, np.asarray(t), K, D)[0][:, 0]
    return uv + noise * np.random.default_rng(seed).normal(size=uv.shape)


def test_four_coplanar_fiducials_match_solvepnp_and_truth():
    world = np.array([[0.0, 0, 0], [50, 0, 0], [50, 40, 0], [0, 40, 0]])  # table corners
    intr = jnp.asarray(camera.from_opencv(K, D))
    exact = registration.register_camera(
        jnp.asarray(world), jnp.asarray(_observe(world, 0.0, 0)), intr
    )
    np.testing.assert_allclose(np.asarray(exact.opk), OPK, atol=1e-9)
    np.testing.assert_allclose(np.asarray(exact.center), CENTER, atol=1e-7)
    uv = _observe(world, 0.3, 1)
    ours = registration.register_camera(jnp.asarray(world), jnp.asarray(uv), intr)
    _, rvec, tvec = cv2.solvePnP(world, uv, K, D, flags=cv2.SOLVEPNP_ITERATIVE)
    assert bool(ours.converged)
    np.testing.assert_allclose(np.asarray(ours.rvec), rvec.ravel(), atol=1e-5)
    np.testing.assert_allclose(np.asarray(ours.tvec), tvec.ravel(), atol=1e-3)


def test_non_coplanar_points_match_solvepnp():
    rng = np.random.default_rng(2)
    world = np.c_[rng.uniform(0, 50, (8, 2)), rng.uniform(0, 10, 8)]
    uv = _observe(world, 0.3, 3)
    ours = registration.register_camera(
        jnp.asarray(world), jnp.asarray(uv), jnp.asarray(camera.from_opencv(K, D))
    )
    _, rvec, tvec = cv2.solvePnP(world, uv, K, D, flags=cv2.SOLVEPNP_ITERATIVE)
    np.testing.assert_allclose(np.asarray(ours.rvec), rvec.ravel(), atol=1e-5)
    np.testing.assert_allclose(np.asarray(ours.tvec), tvec.ravel(), atol=1e-3)
    assert 0.05 < float(ours.rms) < 1.0


def test_too_few_points_raise():
    with pytest.raises(ValueError, match=">= 4 points"):
        registration.register_camera(jnp.zeros((3, 3)), jnp.zeros((3, 2)), jnp.ones(9))


@pytest.mark.parametrize("with_scale", [False, True])
def test_rigid_and_similarity_transform(with_scale):
    rng = np.random.default_rng(5)
    src = rng.normal(size=(10, 3)) * 20
    r = cv2.Rodrigues(np.array([0.4, -1.0, 2.0]))[0]
    s = 1.7 if with_scale else 1.0
    dst = s * src @ r.T + np.array([3.0, -2.0, 10.0])
    fit = registration.rigid_transform(jnp.asarray(src), jnp.asarray(dst), with_scale=with_scale)
    np.testing.assert_allclose(np.asarray(fit.R), r, atol=1e-12)
    np.testing.assert_allclose(float(fit.scale), s, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(fit.t), [3.0, -2.0, 10.0], atol=1e-10)
    assert float(fit.rms) < 1e-10
    # A reflection in the data still gives a proper rotation.
    mirrored = registration.rigid_transform(jnp.asarray(src), jnp.asarray(src * [1, 1, -1]))
    np.testing.assert_allclose(np.linalg.det(np.asarray(mirrored.R)), 1.0, atol=1e-12)
