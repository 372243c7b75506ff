"""Bundle adjustment: a real tiny BAL problem against SciPy, a synthetic problem with a known
solution, SciPy's robust losses, exactly fixed parameters, the Schur solve against a dense solve.

Every bundle_adjust call here has the shapes of dubrovnik-3-7 (3 cameras, 7 points, 19
observations) and the default static options, so the whole file compiles the solver once.
"""


import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import least_squares

from jvtrack.calibration import bundle, schur
from jvtrack.calibration.bal import bal_project, bal_residuals, load_bal
from jvtrack.calibration.bundle import bundle_adjust, robust_residuals, robust_rho


@pytest.fixture(scope="module")
def dubrovnik(shared_data):
    return load_bal(shared_data("bal", "dubrovnik", "dubrovnik-3-7-pre.txt"))


def _numpy_cost(cameras, points, prob, *, loss="linear", f_scale=1.0):
    """SciPy's least_squares cost at the given parameters (max_nfev=1 stops at x0)."""
    c = len(cameras)
    x0 = np.hstack([cameras.ravel(), points.ravel()])

    def fun(x):
        with jax.enable_x64(True):
            return np.asarray(
                bal_residuals(
                    x[: 9 * c].reshape(c, 9),
                    x[9 * c :].reshape(-1, 3),
                    prob.cam_idx,
                    prob.pt_idx,
                    prob.obs,
                )
            ).ravel()

    return (
        fun,
        x0,
        least_squares(fun, x0, method="trf", loss=loss, f_scale=f_scale, max_nfev=1).cost,
    )


def _synthetic():
    """3 cameras around 7 points, 19 noise-free observations (each point seen 2 or 3 times)."""
    rng = np.random.default_rng(3)
    points = rng.uniform(-1.0, 1.0, (7, 3))
    cameras = np.zeros((3, 9))
    cameras[:, :3] = [[0.0, 0.0, 0.0], [0.05, -0.2, 0.02], [-0.04, 0.25, -0.03]]
    cameras[:, 3:6] = [[0.0, 0.0, -6.0], [1.2, 0.1, -6.5], [-1.1, -0.2, -5.8]]
    cameras[:, 6:] = [[500.0, 1e-2, -1e-3], [520.0, -2e-2, 2e-3], [480.0, 5e-3, 1e-3]]
    pairs = [(c, p) for p in range(7) for c in range(3)]
    del pairs[4], pairs[10]  # point 1 unseen by camera 1, point 3 by camera 2
    cam_idx = np.array([c for c, _ in pairs], np.int32)
    pt_idx = np.array([p for _, p in pairs], np.int32)
    with jax.enable_x64(True):
        obs = np.asarray(_project_all(cameras, points, cam_idx, pt_idx))
    return cameras, points, cam_idx, pt_idx, obs


@jax.jit
def _project_all(cameras, points, cam_idx, pt_idx):
    return jax.vmap(bal_project)(cameras[cam_idx], points[pt_idx])


def test_dubrovnik_cost_drops_and_is_what_it_says(dubrovnik):
    fun, x0, start = _numpy_cost(dubrovnik.cameras, dubrovnik.points, dubrovnik)
    result = bundle_adjust(*dubrovnik)
    assert result.cameras.dtype == jnp.float64 and result.cameras.shape == (3, 9)
    # initial cost by hand: 0.5 * SSE of the numpy-checked residuals (12.06 px RMS, 38 values)
    assert float(result.initial_cost) == pytest.approx(start, rel=1e-12)
    assert start == pytest.approx(0.5 * 38 * 12.06**2, rel=1e-3)
    # underdetermined (38 residuals, 48 parameters): SciPy's trf reaches ~1e-17 after 85
    # evaluations; 20 LM iterations here bring 2764 below 0.2 (measured 0.199)
    assert float(result.final_cost) < 2e-4 * start
    _, _, rescored = _numpy_cost(np.asarray(result.cameras), np.asarray(result.points), dubrovnik)
    assert rescored == pytest.approx(float(result.final_cost), rel=1e-9)


def test_dubrovnik_points_match_scipy(dubrovnik):
    """Cameras held: a well-posed problem (each point seen 2-3 times); same optimum as SciPy."""
    result = bundle_adjust(*dubrovnik, fixed_cameras=np.ones(3, bool))
    np.testing.assert_array_equal(result.cameras, dubrovnik.cameras)

    def fun(x):
        with jax.enable_x64(True):
            return np.asarray(
                bal_residuals(
                    dubrovnik.cameras,
                    x.reshape(-1, 3),
                    dubrovnik.cam_idx,
                    dubrovnik.pt_idx,
                    dubrovnik.obs,
                )
            ).ravel()

    scipy = least_squares(
        fun,
        dubrovnik.points.ravel(),
        method="trf",
        x_scale="jac",
        ftol=1e-15,
        xtol=1e-15,
        gtol=1e-15,
    )
    assert scipy.cost > 1.0  # a real residual remains
    assert float(result.final_cost) == pytest.approx(scipy.cost, rel=1e-9)
    np.testing.assert_allclose(result.points, scipy.x.reshape(-1, 3), rtol=1e-6, atol=1e-6)


def test_synthetic_recovers_known_solution_with_fixed_parameters():
    cameras, points, cam_idx, pt_idx, obs = _synthetic()
    fixed_cameras = np.zeros((3, 9), bool)
    fixed_cameras[:2] = True  # cameras 0 and 1 fix the gauge (pose and scale)
    fixed_cameras[2, 7:] = True  # camera 2 keeps its distortion
    fixed_points = np.zeros(7, bool)
    fixed_points[5] = True
    start_cams, start_pts = cameras.copy(), points.copy()
    start_cams[2, :6] += [0.01, -0.02, 0.015, 0.1, -0.05, 0.08]
    start_cams[2, 6] *= 1.02
    start_pts[np.arange(7) != 5] += np.random.default_rng(4).normal(0.0, 0.05, (6, 3))
    start_cams[:2, 6] += 7.0  # wrong but held: the fit may not move them

    result = bundle_adjust(
        start_cams,
        start_pts,
        cam_idx,
        pt_idx,
        obs,
        fixed_cameras=fixed_cameras,
        fixed_points=fixed_points,
    )
    out_cams, out_pts = np.asarray(result.cameras), np.asarray(result.points)
    np.testing.assert_array_equal(out_cams[fixed_cameras], start_cams[fixed_cameras])
    np.testing.assert_array_equal(out_pts[5], start_pts[5])
    assert float(result.final_cost) < float(result.initial_cost)

    # with only the correct values held, the noise-free problem is solved exactly
    start_cams[:2, 6] -= 7.0
    result = bundle_adjust(
        start_cams,
        start_pts,
        cam_idx,
        pt_idx,
        obs,
        fixed_cameras=fixed_cameras,
        fixed_points=fixed_points,
    )
    assert float(result.initial_cost) > 100.0
    assert float(result.final_cost) < 1e-9  # from 659: converged (gradient below tol)
    # f against depth is the weakest direction (narrow field of view): 3e-6 relative measured
    np.testing.assert_allclose(result.cameras, cameras, rtol=2e-5, atol=1e-6)
    np.testing.assert_allclose(result.points, points, atol=1e-5)
    assert bool(result.converged)


@pytest.mark.parametrize("loss", ["huber", "cauchy"])
def test_robust_cost_matches_scipy(dubrovnik, loss):
    _, _, scipy_start = _numpy_cost(
        dubrovnik.cameras, dubrovnik.points, dubrovnik, loss=loss, f_scale=3.0
    )
    result = bundle_adjust(*dubrovnik, loss=loss, f_scale=3.0)
    assert float(result.initial_cost) == pytest.approx(scipy_start, rel=1e-12)
    _, _, scipy_end = _numpy_cost(
        np.asarray(result.cameras), np.asarray(result.points), dubrovnik, loss=loss, f_scale=3.0
    )
    assert float(result.final_cost) == pytest.approx(scipy_end, rel=1e-9)
    assert float(result.final_cost) < 0.01 * scipy_start


@jax.jit
def _robust_values(z, f):
    """rho(z), the rewritten-residual cost, the SciPy-form cost and its gradient, per loss."""
    values = {}
    for loss in bundle.LOSSES:

        def cost(g, loss=loss):
            return 0.5 * jnp.sum(robust_residuals(g, 2.0, loss=loss) ** 2)

        values[loss] = (
            robust_rho(z, loss=loss),
            cost(f),
            0.5 * 4.0 * jnp.sum(robust_rho((f / 2.0) ** 2, loss=loss)),
            jax.grad(cost)(f),
        )
    return values


def test_robust_rho_definitions_and_gradients():
    z = np.array([0.0, 1e-12, 0.25, 1.0, 4.0, 100.0])
    f = np.array([-7.0, -0.5, 0.0, 1e-9, 2.0, 30.0])
    with jax.enable_x64(True):
        values = _robust_values(z, f)
    expected = {"linear": z, "huber": [0.0, 1e-12, 0.25, 1.0, 3.0, 19.0], "cauchy": np.log1p(z)}
    for loss, (rho, cost, scipy_form, grad) in values.items():
        np.testing.assert_allclose(rho, expected[loss], rtol=1e-12, atol=1e-20)
        np.testing.assert_allclose(cost, scipy_form, rtol=1e-12)
        assert np.all(np.isfinite(grad))
    with pytest.raises(ValueError, match="loss must be one of"):
        robust_rho(z, loss="soft_l1")


def test_robust_slope_is_the_derivative_of_the_robust_residual():
    f = np.concatenate([np.linspace(-9.0, 9.0, 721), [0.0, 1e-9, -2.0, 2.0 + 1e-7]])
    with jax.enable_x64(True):
        f = jnp.asarray(f)
        for code in range(len(bundle.LOSSES)):
            loss_code = jnp.asarray(code)
            want = jax.vmap(jax.grad(bundle._robust), in_axes=(0, None, None))(
                f, 2.0, loss_code)
            np.testing.assert_allclose(bundle._robust_slope(f, 2.0, loss_code), want,
                                       rtol=1e-12, atol=1e-15)


@jax.jit
def _linearization_and_autodiff(x, cam_idx, pt_idx, obs, weight, f_scale, loss_code):
    num_cameras = 3
    ours = bundle._linearize(x, cam_idx, pt_idx, obs, weight, f_scale, loss_code,
                             num_cameras=num_cameras, run=schur.CAMERA_RUN)

    def residual(camera, point, observed, w):  # one observation's robust residual (2,)
        raw = (bal_project(camera, point) - observed) * w
        return bundle._robust(raw, f_scale, loss_code)

    cameras, points = bundle._split(x, num_cameras)
    jc, jp = jax.vmap(jax.jacfwd(residual, argnums=(0, 1)))(
        cameras[cam_idx], points[pt_idx], obs, weight)
    return ours, (jax.vmap(residual)(cameras[cam_idx], points[pt_idx], obs, weight), jc, jp)


@pytest.mark.parametrize("loss", ["linear", "cauchy"])
def test_closed_form_linearization_matches_autodiff(loss):
    """bundle._linearize's closed-form Jacobian blocks against jax.jacfwd of the BAL projection
    and robust loss, on camera runs with weight-0 padding and one camera at the zero rotation."""
    cameras, points, cam_idx, pt_idx, obs = _synthetic()
    cameras = cameras.copy()
    cameras[0, :3] = 0.0
    cameras[2, 7:] = [0.3, -0.2]  # strong distortion: its terms matter
    obs = obs + np.random.default_rng(6).normal(0.0, 3.0, obs.shape)  # residuals beyond f_scale
    source, weight = schur.camera_runs(cam_idx, num_cameras=3)
    x = np.concatenate([cameras.ravel(), points.ravel()])
    with jax.enable_x64(True):
        ours, want = _linearization_and_autodiff(
            x, cam_idx[source], pt_idx[source], obs[source], weight, 2.0,
            bundle._loss_code(loss))
    for a, b in zip(ours, want):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-9 * np.max(np.abs(b)))
    assert np.all(np.asarray(ours[1])[weight == 0] == 0)


@jax.jit
def _schur_steps(jc, jp, r, diag_c, diag_p, cam_idx, pt_idx, pairs):
    blocks = schur.normal_blocks(jc, jp, r, cam_idx, pt_idx, num_cameras=3, num_points=7)
    dense = schur.dense_step(jc, jp, blocks, diag_c, diag_p, cam_idx, pt_idx, pairs)
    pcg = schur.pcg_step(jc, jp, blocks, diag_c, diag_p, cam_idx, pt_idx, maxiter=200, tol=1e-14,
                         eta=0.0)
    return blocks, dense, pcg


def test_schur_steps_match_dense_solve():
    """Both Schur steps solve (J^T J + D) d = -J^T r exactly as a dense solve of the full system
    (random Jacobian blocks on the synthetic problem's structure)."""
    _, _, cam_idx, pt_idx, obs = _synthetic()
    rng = np.random.default_rng(5)
    m = len(obs)
    jc, jp, r = rng.normal(size=(m, 2, 9)), rng.normal(size=(m, 2, 3)), rng.normal(size=(m, 2))
    jac = np.zeros((2 * m, 27 + 21))
    for k, (c, p) in enumerate(zip(cam_idx, pt_idx)):
        jac[2 * k : 2 * k + 2, 9 * c : 9 * c + 9] = jc[k]
        jac[2 * k : 2 * k + 2, 27 + 3 * p : 27 + 3 * p + 3] = jp[k]
    damping = rng.uniform(0.1, 1.0, 48)
    want = np.linalg.solve(jac.T @ jac + np.diag(damping), -jac.T @ r.ravel())
    pairs = schur.observation_pairs(cam_idx, pt_idx, num_cameras=3, num_points=7)
    assert len(pairs.first) == 64 and np.sum(pairs.weight > 0) == 19 + sum(
        n * (n - 1) // 2 for n in np.bincount(pt_idx)
    )
    with jax.enable_x64(True):
        blocks, (dc, dp), (pc, pp, iterations) = _schur_steps(
            jc,
            jp,
            r,
            damping[:27].reshape(3, 9),
            damping[27:].reshape(7, 3),
            cam_idx,
            pt_idx,
            pairs,
        )
    jtj = jac.T @ jac
    np.testing.assert_allclose(blocks.u[1], jtj[9:18, 9:18], rtol=1e-12)
    np.testing.assert_allclose(blocks.v[4], jtj[27 + 12 : 27 + 15, 27 + 12 : 27 + 15], rtol=1e-12)
    np.testing.assert_allclose(np.hstack([np.ravel(dc), np.ravel(dp)]), want, rtol=1e-9)
    np.testing.assert_allclose(np.hstack([np.ravel(pc), np.ravel(pp)]), want, rtol=1e-8)
    assert 0 < int(iterations) <= 27  # CG converges in at most n steps (27 camera unknowns)


def test_observation_order_does_not_change_the_result():
    """The solver regroups the observations by camera (``schur.camera_runs``): any order of the
    same observations gives the same optimum."""
    cameras, points, cam_idx, pt_idx, obs = _synthetic()
    start, start_points = cameras.copy(), points + 0.02
    start[2, 3:6] += 0.05
    order = np.random.default_rng(6).permutation(len(obs))
    held = np.arange(3) < 2  # the gauge
    one = bundle_adjust(start, start_points, cam_idx, pt_idx, obs, fixed_cameras=held)
    other = bundle_adjust(start, start_points, cam_idx[order], pt_idx[order], obs[order],
                          fixed_cameras=held)
    assert float(one.final_cost) < 1e-6 * float(one.initial_cost)
    np.testing.assert_allclose(other.cameras, one.cameras, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(other.points, one.points, rtol=1e-7, atol=1e-9)
    assert float(other.initial_cost) == pytest.approx(float(one.initial_cost), rel=1e-12)


def test_same_shapes_compile_once(dubrovnik):
    cameras, points, cam_idx, pt_idx, obs = _synthetic()
    bundle_adjust(cameras, points, cam_idx, pt_idx, obs)
    before = bundle._bundle_adjust._cache_size()
    bundle_adjust(*dubrovnik, loss="cauchy", f_scale=5.0, fixed_points=np.arange(7) < 2)
    assert bundle._bundle_adjust._cache_size() == before


def test_float32_default_is_left_alone():
    cameras, points, cam_idx, pt_idx, obs = _synthetic()
    result = bundle_adjust(cameras, points, cam_idx, pt_idx, obs)
    assert result.points.dtype == jnp.float64
    assert jnp.zeros(2).dtype == jnp.float32  # float32 trackers in the same process still work
    assert (jnp.ones(3, jnp.float32) * 2.0).dtype == jnp.float32


def test_bad_inputs_are_named():
    cameras, points, cam_idx, pt_idx, obs = _synthetic()
    cases = [
        (dict(cameras=cameras[:, :8]), "cameras must be"),
        (dict(points=points[:, :2]), "points must be"),
        (dict(obs=obs[:-1]), "obs must be"),
        (dict(cam_idx=cam_idx + 1), "cam_idx has values outside"),
        (dict(pt_idx=pt_idx - 1), "pt_idx has values outside"),
    ]
    base = dict(cameras=cameras, points=points, cam_idx=cam_idx, pt_idx=pt_idx, obs=obs)
    for change, message in cases:
        with pytest.raises(ValueError, match=message):
            bundle_adjust(**{**base, **change})
    with pytest.raises(ValueError, match="loss must be one of"):
        bundle_adjust(**base, loss="l1")
    with pytest.raises(ValueError, match="f_scale must be positive"):
        bundle_adjust(**base, loss="huber", f_scale=0.0)
    with pytest.raises(ValueError, match="fixed_cameras must be"):
        bundle_adjust(**base, fixed_cameras=np.zeros((3, 4), bool))
