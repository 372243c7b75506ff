"""The Schur solver's pieces against hand-computed cases and numpy: the observations' camera
runs, the per-camera products and sums over them, and PCG's stopping rules (Ceres'
quadratic-model rule with its forcing ``eta``, and the residual rule)."""

import jax
import numpy as np
import pytest

from jvtrack.calibration import schur


def test_camera_runs_hand_computed():
    # cameras of 5 observations; runs of 2; 3 cameras (camera 1 unseen)
    source, weight = schur.camera_runs(np.array([2, 0, 2, 2, 0]), num_cameras=3, run=2)
    # camera 0: observations 1, 4; camera 2: 0, 2, 3 and a copy of 3 to fill its run; then
    # copies to 2 * ceil((5 + 3 * (2 - 1)) / 2) = 8 in all
    np.testing.assert_array_equal(source, [1, 4, 0, 2, 3, 3, 3, 3])
    np.testing.assert_array_equal(weight, [1, 1, 1, 1, 1, 0, 0, 0])


def test_camera_runs_layout_on_random_cameras():
    rng = np.random.default_rng(0)
    cam_idx = rng.integers(0, 40, 1000)
    cam_idx[cam_idx == 7] = 8  # one camera unseen
    source, weight = schur.camera_runs(cam_idx, num_cameras=40, run=16)
    assert len(source) == 16 * -(-(1000 + 40 * 15) // 16)  # a function of M and C alone
    runs = cam_idx[source].reshape(-1, 16)
    assert np.all(runs == runs[:, :1])  # one camera per run
    assert np.all(np.diff(runs[:, 0]) >= 0)  # runs sorted by camera
    real = source[weight > 0]
    np.testing.assert_array_equal(np.sort(real), np.arange(1000))  # each observation once
    assert set(np.unique(weight)) == {0.0, 1.0}


def test_camera_gram_matches_numpy_in_runs_and_in_any_order():
    rng = np.random.default_rng(1)
    cam_idx = rng.integers(0, 6, 90)
    a, b = rng.normal(size=(90, 2, 9)), rng.normal(size=(90, 2, 3))
    want = np.zeros((6, 9, 3))
    for m, c in enumerate(cam_idx):
        want[c] += a[m].T @ b[m]
    source, weight = schur.camera_runs(cam_idx, num_cameras=6, run=4)
    with jax.enable_x64(True):
        any_order = schur.camera_gram(a, b, cam_idx, num_cameras=6, run=1)
        in_runs = schur.camera_gram(a[source] * weight[:, None, None], b[source], cam_idx[source],
                                    num_cameras=6, run=4)
    np.testing.assert_allclose(any_order, want, rtol=1e-12)
    np.testing.assert_allclose(in_runs, want, rtol=1e-12)


def test_camera_rows_apply_and_transpose_sum_match_numpy_in_runs_and_in_any_order():
    rng = np.random.default_rng(3)
    cam_idx = rng.integers(0, 6, 90)
    jc, x, z = rng.normal(size=(90, 2, 9)), rng.normal(size=(6, 9)), rng.normal(size=(90, 2))
    want_apply = np.einsum("mki,mi->mk", jc, x[cam_idx])
    want_sum = np.zeros((6, 9))
    for m, c in enumerate(cam_idx):
        want_sum[c] += jc[m].T @ z[m]
    source, weight = schur.camera_runs(cam_idx, num_cameras=6, run=4)
    with jax.enable_x64(True):
        for run, order, w in ((1, np.arange(90), np.ones(90)), (4, source, weight)):
            np.testing.assert_array_equal(schur.camera_rows(x, cam_idx[order], run=run),
                                          x[cam_idx[order]])
            applied = schur.camera_apply(jc[order], x, cam_idx[order], run=run)
            np.testing.assert_allclose(applied, want_apply[order], rtol=1e-12)
            summed = schur.camera_transpose_sum(jc[order] * w[:, None, None], z[order],
                                                cam_idx[order], num_cameras=6, run=run)
            np.testing.assert_allclose(summed, want_sum, rtol=1e-12)


def _numpy_pcg(s, rhs, precond, *, eta, tol, maxiter):
    """Preconditioned CG on a dense system with Ceres' two stopping rules, in numpy."""
    x, r = np.zeros_like(rhs), rhs.copy()
    z = precond @ r
    p, rz, q_last = z.copy(), r @ z, 0.0
    for i in range(1, maxiter + 1):
        sp = s @ p
        alpha = rz / (p @ sp)
        x, r = x + alpha * p, r - alpha * sp
        q = -x @ (rhs + r)
        if (eta > 0 and i * (q - q_last) / q < eta) or np.linalg.norm(r) <= tol * np.linalg.norm(
                rhs):
            return x, i
        z = precond @ r
        rz, rz_last = r @ z, rz
        p, q_last = z + (rz / rz_last) * p, q
    return x, maxiter


@pytest.mark.parametrize("eta, tol, run", [(0.1, 0.0, 1), (0.01, 0.0, 1), (0.0, 1e-3, 1),
                                           (0.1, 0.0, 4)])
def test_pcg_stops_as_ceres_does(eta, tol, run):
    """``pcg_step``'s reduced camera step and iteration count against numpy's CG on the explicit
    reduced system S, with the same Schur-Jacobi preconditioner and stopping rule; with
    ``run`` > 1 on the observations in camera runs (weight-0 padding)."""
    rng = np.random.default_rng(2)
    num_cameras, num_points, m = 6, 40, 160
    # each point seen by 4 distinct cameras (as in bundle adjustment: one observation of a
    # point per camera, which the Schur-Jacobi blocks assume)
    cam_idx = np.concatenate([rng.permutation(num_cameras)[:4] for _ in range(num_points)])
    pt_idx = np.repeat(np.arange(num_points), 4)
    jc, jp, r = rng.normal(size=(m, 2, 9)), rng.normal(size=(m, 2, 3)), rng.normal(size=(m, 2))
    n_c = 9 * num_cameras
    jac = np.zeros((2 * m, n_c + 3 * num_points))
    for k, (c, p) in enumerate(zip(cam_idx, pt_idx)):
        jac[2 * k : 2 * k + 2, 9 * c : 9 * c + 9] = jc[k]
        jac[2 * k : 2 * k + 2, n_c + 3 * p : n_c + 3 * p + 3] = jp[k]
    damping = rng.uniform(0.01, 0.1, jac.shape[1])
    h = jac.T @ jac + np.diag(damping)
    g = jac.T @ r.ravel()
    hpp_inv = np.linalg.inv(h[n_c:, n_c:])
    s = h[:n_c, :n_c] - h[:n_c, n_c:] @ hpp_inv @ h[n_c:, :n_c]
    rhs = -g[:n_c] + h[:n_c, n_c:] @ hpp_inv @ g[n_c:]
    precond = np.zeros_like(s)
    for c in range(num_cameras):
        block = slice(9 * c, 9 * c + 9)
        precond[block, block] = np.linalg.inv(s[block, block])
    want, want_iterations = _numpy_pcg(s, rhs, precond, eta=eta, tol=tol, maxiter=50)
    assert 1 < want_iterations < 50  # the rule, not the cap, stops both
    source, weight = (schur.camera_runs(cam_idx, num_cameras=num_cameras, run=run) if run > 1
                      else (np.arange(m), np.ones(m)))  # run 1: the input's order
    jc, jp, r = (a[source] * weight.reshape(-1, *[1] * (a.ndim - 1)) for a in (jc, jp, r))
    with jax.enable_x64(True):
        blocks = schur.normal_blocks(jc, jp, r, cam_idx[source], pt_idx[source],
                                     num_cameras=num_cameras, num_points=num_points, run=run)
        dc, _, iterations = schur.pcg_step(
            jc, jp, blocks, damping[:n_c].reshape(-1, 9), damping[n_c:].reshape(-1, 3),
            cam_idx[source], pt_idx[source], maxiter=50, tol=tol, eta=eta, run=run)
    assert int(iterations) == want_iterations
    np.testing.assert_allclose(np.ravel(dc), want, rtol=1e-8, atol=1e-12)
