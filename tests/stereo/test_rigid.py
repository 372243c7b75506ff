"""The LED triangle as one rigid body: its model, its placement against numpy's Kabsch fit,
and its pose from both images against scipy's least squares on the same residuals."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from jvtrack.stereo import rig, rigid, tip

RNG = np.random.default_rng(7)
SIDES = np.array([60.0, 52.0, 47.0])


def _kabsch(model, points):
    """numpy: the rigid motion of model (3, 3) nearest points (3, 3) (SVD, no reflection)."""
    mc, pc = model.mean(0), points.mean(0)
    u, _, vt = np.linalg.svd((model - mc).T @ (points - pc))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    return (model - mc) @ (vt.T @ np.diag([1.0, 1.0, d]) @ u.T).T + pc


def _pose(n):
    """n random rigid motions: rotations (n, 3, 3), translations (n, 3) about 1 m ahead."""
    rots = Rotation.random(n, random_state=3).as_matrix()
    return rots, RNG.normal(0.0, 60.0, (n, 3)) + [0.0, 0.0, 1000.0]


def _rig():
    stereo = rig.default_rig()
    focal = np.asarray(stereo.intrinsics)[:, :2]
    return np.asarray(stereo.R), np.asarray(stereo.T), focal


def _observe(leds, R, T):
    """Exact undistorted normalized centers (2, 3, 2) of LEDs (3, 3) in the left frame."""
    cams = np.stack([leds, leds @ R.T + T])
    return cams[..., :2] / cams[..., 2:]


def test_triangle_has_the_sides_and_faces_plus_z():
    t = np.asarray(rigid.triangle(jnp.asarray(SIDES)))
    np.testing.assert_allclose(np.linalg.norm(t - np.roll(t, -1, axis=0), axis=-1), SIDES,
                               rtol=1e-6)
    np.testing.assert_allclose(t.mean(0), 0.0, atol=1e-5)
    np.testing.assert_allclose(t[:, 2], 0.0)
    assert np.asarray(tip.normal(t))[2] > 0


def test_place_is_the_kabsch_fit():
    model = np.asarray(rigid.triangle(jnp.asarray(SIDES)), np.float64)
    rots, trans = _pose(20)
    points = model @ rots.transpose(0, 2, 1) + trans[:, None] + RNG.normal(0, 0.5, (20, 3, 3))
    got = np.asarray(rigid.place(jnp.asarray(points), jnp.asarray(SIDES)))
    want = np.stack([_kabsch(model, p) for p in points])
    np.testing.assert_allclose(got, want, atol=1e-3)  # float32 at 1 m
    # the LEDs' center and normal kept: (7.7)'s tip is the same
    np.testing.assert_allclose(tip.tip(got, 90.0), tip.tip(points, 90.0), atol=1e-3)


def _scipy_fit(start, xy, R, T, focal):
    """scipy, float64: the motion of start (3, 3) that minimizes the squared px residuals."""
    c = start.mean(0)

    def moved(p):
        return (start - c) @ Rotation.from_rotvec(p[:3]).as_matrix().T + c + p[3:]

    def residuals(p):
        pts = moved(p)
        cams = np.stack([pts, pts @ R.T + T])
        return ((cams[..., :2] / cams[..., 2:] - xy) * focal[:, None, :]).ravel()

    return moved(least_squares(residuals, np.zeros(6), xtol=1e-14, ftol=1e-14, gtol=1e-14).x)


def test_fit_recovers_the_pose_from_exact_centers():
    R, T, focal = _rig()
    model = np.asarray(rigid.triangle(jnp.asarray(SIDES)), np.float64)
    rots, trans = _pose(10)
    fit = jax.jit(rigid.fit)
    for r, t in zip(rots, trans):
        true = model @ r.T + t
        start = true + RNG.normal(0.0, 0.5, (3, 3))  # triangulated LEDs half a mm off
        got = np.asarray(fit(jnp.asarray(start, jnp.float32),
                             jnp.asarray(_observe(true, R, T), jnp.float32),
                             R.astype(np.float32), T.astype(np.float32),
                             focal.astype(np.float32), jnp.asarray(SIDES, jnp.float32)))
        np.testing.assert_allclose(got, true, atol=2e-3)


def test_fit_is_the_least_squares_pose_on_noisy_centers():
    R, T, focal = _rig()
    model = np.asarray(rigid.triangle(jnp.asarray(SIDES)), np.float64)
    rots, trans = _pose(10)
    for r, t in zip(rots, trans):
        true = model @ r.T + t
        xy = _observe(true, R, T) + RNG.normal(0.0, 0.05, (2, 3, 2)) / focal[:, None, :]
        start = np.asarray(rigid.place(jnp.asarray(true + RNG.normal(0, 0.5, (3, 3))),
                                       jnp.asarray(SIDES)), np.float64)
        got = np.asarray(rigid.fit(jnp.asarray(start, jnp.float32), jnp.asarray(xy, jnp.float32),
                                   R.astype(np.float32), T.astype(np.float32),
                                   focal.astype(np.float32), jnp.asarray(SIDES, jnp.float32)))
        np.testing.assert_allclose(got, _scipy_fit(start, xy, R, T, focal), atol=2e-3)


def test_fit_beats_triangulating_each_led():
    """Centers with 0.05 px errors: the rigid fit's LEDs are nearer the truth than the LEDs
    triangulated one by one (cv2's DLT), by more than a quarter."""
    cv2 = pytest.importorskip("cv2")
    R, T, focal = _rig()
    model = np.asarray(rigid.triangle(jnp.asarray(SIDES)), np.float64)
    rots, trans = _pose(40)
    fit = jax.jit(rigid.fit)
    err_fit, err_tri = [], []
    for r, t in zip(rots, trans):
        true = model @ r.T + t
        xy = _observe(true, R, T) + RNG.normal(0.0, 0.05, (2, 3, 2)) / focal[:, None, :]
        h = cv2.triangulatePoints(np.hstack([np.eye(3), np.zeros((3, 1))]),
                                  np.hstack([R, T[:, None]]), xy[0].T, xy[1].T)
        tri = (h[:3] / h[3]).T
        got = np.asarray(fit(jnp.asarray(tri, jnp.float32), jnp.asarray(xy, jnp.float32),
                             R.astype(np.float32), T.astype(np.float32),
                             focal.astype(np.float32), jnp.asarray(SIDES, jnp.float32)))
        err_fit.append(got - true)
        err_tri.append(tri - true)
    rms = [np.sqrt(np.mean(np.sum(np.square(e), -1))) for e in (err_fit, err_tri)]
    assert rms[0] < 0.75 * rms[1], rms
