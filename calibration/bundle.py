"""Bundle adjustment of BAL cameras and points: Levenberg-Marquardt with an exact Schur step.

The problem: minimize ``0.5 * sum(residuals ** 2)`` (or the robust cost below) over every camera
``(C, 9)`` and point ``(P, 3)`` of a BAL problem (camera model: ``bal.projection``). The solver
is Ceres' trust-region Levenberg-Marquardt, the loop of ``lm.minimize`` (trust region,
acceptance test on actual over predicted cost drop, stopping rules), with a step solver that
exploits the structure:

* Linearization: each observation's residual depends on one camera and one point, so the
  Jacobian is per-observation blocks ``(M, 2, 9)`` and ``(M, 2, 3)``, in closed form
  (``_linearize``, one pass over the observations), Jacobi-scaled by ``1 / (1 + ||J_i||)`` at
  the first linearization (Ceres' ``jacobi_scaling``). Fixed parameters get scale 0.
* Step: ``(J^T J + D / radius) dz = -J^T r``, ``D = clip(diag(J^T J), 1e-6, 1e32)``, solved by
  eliminating the points (``schur.py``): a dense Cholesky of the reduced camera system
  (``linear_solver="dense"``, Ceres' DENSE_SCHUR: exact) or PCG on it with Schur-Jacobi
  preconditioning (``"pcg"``, Ceres' ITERATIVE_SCHUR, stopped by Ceres' truncated-Newton rule
  with forcing ``eta`` 0.1 or at 50 iterations); ``"auto"`` takes dense up to
  ``DENSE_MAX_CAMERAS`` cameras and ``DENSE_MAX_PAIRS_PER_OBSERVATION`` pairs of observations of
  one point per observation, PCG beyond. The observations are regrouped by camera into runs
  (``schur.camera_runs``), so that the per-camera sums are matrix products; their order in the
  input does not matter.
* Stopping (Ceres' rules and defaults, ``lm.minimize``): ``|cost change| <= function_tolerance *
  cost`` (1e-6), ``max |J^T r| <= gradient_tolerance`` (1e-10, unscaled parameters), ``||step||
  <= parameter_tolerance * (||x|| + parameter_tolerance)`` (1e-8), or ``maxiter`` steps (50,
  accepted or not). Tolerances are traced arguments: changing them does not recompile.

Bundle adjustment keeps this in-house loop rather than jaxopt's ``LevenbergMarquardt`` (the
solver of mono and stereo calibration): jaxopt hands its linear solver a dense Jacobian or only
the product ``v -> J^T J v``, while the Schur elimination needs the per-observation Jacobian
blocks and the point blocks of ``J^T J``. jaxopt also damps with ``mu I`` instead of Ceres'
``diag(J^T J)`` and evaluates the Jacobian on both branches of its gain test, so even a dense
Schur solve recovered from products would relinearize on every rejected step. jaxopt's
``implicit_diff.custom_root`` still gives the gradients (below).

Gradients (reverse mode: ``jax.grad``, ``jax.vjp``) reach ``obs``, ``f_scale`` and the initial
values of fixed parameters, by implicit differentiation of ``grad cost(x*) = 0`` on the free
parameters (``lm.implicit_solve``: a dense Hessian solve for small problems, CG beyond). They
need a problem without gauge freedom (hold enough cameras fixed): otherwise the Hessian is
singular.

Robust losses (SciPy's ``least_squares`` definitions, applied to each residual component): with
``z = (f / f_scale) ** 2`` the cost is ``0.5 * f_scale**2 * sum(rho(z))``, ``rho(z) = z``
(linear), ``z if z <= 1 else 2 sqrt(z) - 1`` (huber), ``log1p(z)`` (cauchy). LM runs on the
rewritten residuals ``f * sqrt(rho(z) / z)``, whose half sum of squares is exactly that cost
(so its gradient is the robust gradient; the Gauss-Newton model differs from SciPy's Triggs
correction, the minimized function does not).
"""
from __future__ import annotations

import inspect
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxopt import implicit_diff

from jvtrack.calibration import compiler_options, lm, schur
from jvtrack.calibration.bal import CAMERA_SIZE, POINT_SIZE, bal_residuals, projection
from jvtrack.calibration.lm import TERMINATIONS  # noqa: F401 (bundle.TERMINATIONS)
from jvtrack.calibration.rotation import rodrigues_left_jacobian, rodrigues_to_matrix

LOSSES = ("linear", "huber", "cauchy")
LINEAR_SOLVERS = ("auto", "dense", "pcg")
# "auto" takes the dense solve up to 1,800 camera unknowns and 2 pairs of observations of one
# point per observation: forming S costs 81 multiply-adds x 3 per pair, so on long tracks PCG is
# cheaper (``benchmarks/bundle_adjustment_vs_ceres.py --dense`` times both)
DENSE_MAX_CAMERAS = 200
DENSE_MAX_PAIRS_PER_OBSERVATION = 2.0


class BundleResult(NamedTuple):
    cameras: jax.Array  # (C, 9) float64 adjusted BAL cameras
    points: jax.Array  # (P, 3) float64 adjusted points
    initial_cost: jax.Array  # () float64 cost at the input (robust cost when a loss is set)
    final_cost: jax.Array  # () float64 cost at the result
    iterations: jax.Array  # () int LM steps tried (accepted or rejected, as Ceres counts)
    gradient_norm: jax.Array  # () max |J^T r| over the free parameters at the result
    converged: jax.Array  # () bool a tolerance was met (not maxiter, not lack of progress)
    termination: jax.Array  # () int index into TERMINATIONS


def _rho_over_z(z, loss_code):
    """``rho(z) / z`` (-> 1 as z -> 0) for the loss ``LOSSES[loss_code]`` (an int array, so that
    every loss shares one compiled function)."""
    tiny = z < 1e-8
    safe = jnp.where(tiny, 1.0, z)
    huber = jnp.where(z <= 1.0, 1.0, (2.0 * jnp.sqrt(safe) - 1.0) / safe)
    cauchy = jnp.where(tiny, 1.0 - 0.5 * z, jnp.log1p(safe) / safe)
    return jnp.select([loss_code == 1, loss_code == 2], [huber, cauchy], jnp.ones_like(z))


def robust_rho(z, *, loss="linear"):
    """SciPy's ``least_squares`` loss ``rho(z)`` of squared scaled residuals.

    Args:
      z: (...) float ``(f / f_scale) ** 2`` (non-negative).
      loss: "linear", "huber" or "cauchy".
    Returns:
      (...) float ``rho(z)``: ``z``; ``z if z <= 1 else 2 sqrt(z) - 1``; ``log1p(z)``. The
      cost is ``0.5 * f_scale**2 * sum(rho(z))``.
    """
    return z * _rho_over_z(z, _loss_code(loss))


def robust_residuals(f, f_scale, *, loss="linear"):
    """Residuals rewritten so that ``0.5 * sum(out ** 2)`` is the robust cost.

    Args:
      f: (...) float raw residuals; f_scale: () float > 0, the inlier scale (units of f).
      loss: "linear", "huber" or "cauchy".
    Returns:
      (...) float ``f * sqrt(rho(z) / z)`` with ``z = (f / f_scale) ** 2``: ``f`` itself for
      "linear", smooth at ``f = 0`` for all three.
    """
    return _robust(f, f_scale, _loss_code(loss))


def _loss_code(loss):
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {LOSSES}, got {loss!r}")
    return jnp.asarray(LOSSES.index(loss), jnp.int32)


def _robust(f, f_scale, loss_code):
    return f * jnp.sqrt(_rho_over_z((f / f_scale) ** 2, loss_code))


def _split(x, num_cameras):
    split = CAMERA_SIZE * num_cameras
    return x[:split].reshape(num_cameras, CAMERA_SIZE), x[split:].reshape(-1, POINT_SIZE)


def _residuals(x, cam_idx, pt_idx, obs, weight, f_scale, loss_code, *, num_cameras):
    """(M, 2) robust residuals (``_robust``) of the weighted observations at x (n,)."""
    cameras, points = _split(x, num_cameras)
    raw = bal_residuals(cameras, points, cam_idx, pt_idx, obs) * weight[:, None]
    return _robust(raw, f_scale, loss_code)


def _cost(x, cam_idx, pt_idx, obs, weight, f_scale, loss_code, *, num_cameras):
    return 0.5 * jnp.sum(_residuals(x, cam_idx, pt_idx, obs, weight, f_scale, loss_code,
                                    num_cameras=num_cameras) ** 2)


def _robust_slope(f, f_scale, loss_code):
    """d/df of the robust residual ``f * sqrt(rho(z) / z)``, elementwise (same shape as f).

    In closed form (tested against ``jax.grad``): with the residual ``sign(f) f_scale
    sqrt(rho(z))``, 1 (linear), ``1 / sqrt(2 sqrt(z) - 1)`` beyond z = 1 (huber),
    ``sqrt(z / log1p(z)) / (1 + z)`` (cauchy; ``1 - 3 z / 4`` below z = 1e-8).
    """
    z = (f / f_scale) ** 2
    tiny = z < 1e-8
    safe = jnp.where(tiny, 1.0, z)
    huber = jnp.where(z <= 1.0, 1.0, 1.0 / jnp.sqrt(2.0 * jnp.sqrt(safe) - 1.0))
    cauchy = jnp.where(tiny, 1.0 - 0.75 * z, jnp.sqrt(safe / jnp.log1p(safe)) / (1.0 + safe))
    return jnp.select([loss_code == 1, loss_code == 2], [huber, cauchy], jnp.ones_like(z))


def _linearize(x, cam_idx, pt_idx, obs, weight, f_scale, loss_code, *, num_cameras, run):
    """Robust residuals (M, 2) and their per-observation Jacobian blocks (M, 2, 9), (M, 2, 3),
    times the observations' weights (M,) (0 for ``schur.camera_runs``' padding); run: the
    observations' camera runs (``schur.camera_rows``).

    The derivatives in closed form, by the chain rule through the camera-frame point
    ``P = R X + t`` and ``p = -P[:2] / P[2]``: ``d proj / dP = -f / P_z [A | A p]`` with
    ``A = d I + 2 (k1 + 2 k2 r2) p p^T`` (``d = 1 + k1 r2 + k2 r2^2``), ``dP/dr = -skew(R X)
    J_l(r)`` (``rotation.rodrigues_left_jacobian``, once per camera), ``dP/dt = I``, ``dP/dX =
    R``, ``d proj / d(f, k1, k2) = [d p, f r2 p, f r2^2 p]``; the loss's slope last. Closed
    forms instead of ``jax.jacfwd`` (the same numbers, tested against it) for fewer traced
    operations and fusions, so a shorter compile (decision record: "Bundle adjustment's
    compile: closed-form Jacobian blocks, one scatter per kind of block").
    """
    cameras, points = _split(x, num_cameras)
    rotations = rodrigues_to_matrix(cameras[:, :3])  # (C, 3, 3)
    left = rodrigues_left_jacobian(cameras[:, :3])  # (C, 3, 3)
    rot, left, cams = (schur.camera_rows(a, cam_idx, run=run) for a in (rotations, left, cameras))
    model = projection(rot, cams, points[pt_idx])
    f, k1, k2 = cams[:, 6:7], cams[:, 7:8], cams[:, 8:9]  # (M, 1) each
    p, r2, d = model.p, model.r2, model.radial
    raw = (model.pixels - obs) * weight[:, None]
    c = 2.0 * (k1 + 2.0 * k2 * r2)
    scale = -f / model.p_cam[:, 2:3]  # (M, 1)
    a = (d[:, :, None] * jnp.eye(2, dtype=p.dtype) + c[:, :, None] * p[:, :, None] * p[:, None, :])
    d_proj_dp = scale[:, :, None] * jnp.concatenate(
        [a, ((d + c * r2) * p)[:, :, None]], axis=-1)  # (M, 2, 3)
    # row i of d_proj_dp @ -skew(R X) is cross(R X, row i)
    cross = jnp.cross(model.rx[:, None, :], d_proj_dp)
    d_proj_di = jnp.stack([d * p, f * r2 * p, f * r2 * r2 * p], axis=-1)  # (M, 2, 3)
    slope = _robust_slope(raw, f_scale, loss_code)[:, :, None] * weight[:, None, None]
    jc = jnp.concatenate([schur.mat_mat(cross, left), d_proj_dp, d_proj_di], axis=-1)
    jp = schur.mat_mat(d_proj_dp, rot)
    return _robust(raw, f_scale, loss_code), slope * jc, slope * jp


class _Linearization(NamedTuple):
    residual: jax.Array  # (M, 2) robust residuals
    jc: jax.Array  # (M, 2, 9) scaled camera blocks
    jp: jax.Array  # (M, 2, 3) scaled point blocks
    blocks: schur.NormalBlocks
    scale_c: jax.Array  # (C, 9) Jacobi scaling (0: held), from the first linearization
    scale_p: jax.Array  # (P, 3)


def _schur_solver(data, free, pairs, tolerances, *, num_cameras, num_points, linear_solver,
                  pcg_maxiter) -> lm.StepSolver:
    """The step solver of bundle adjustment for ``lm.minimize`` (module docstring).

    data: (cam_idx, pt_idx, obs, weight, f_scale, loss_code) as ``_linearize`` takes them;
    free: (n,) bool; pairs: ``schur.Pairs`` ("dense") or None ("pcg"); tolerances: (5,) [...,
    pcg tolerance, pcg eta]. The linearization is computed in one place (``linearize``), so
    it is compiled once.
    """
    cam_idx, pt_idx = data[0], data[1]
    free_c, free_p = _split(free, num_cameras)
    run = schur.CAMERA_RUN

    def linearize(x, previous, first):
        r, jc, jp = _linearize(x, *data, num_cameras=num_cameras, run=run)
        unscaled = schur.normal_blocks(jc, jp, r, cam_idx, pt_idx, num_cameras=num_cameras,
                                       num_points=num_points, run=run)
        # the Jacobi scaling from the squared column norms, U's and V's diagonals, of the first
        # linearization; the blocks are scaled after they are summed, so that each is summed once
        def scaling(block, free_part, last):
            norm = jnp.sqrt(jnp.diagonal(block, axis1=1, axis2=2))
            return jnp.where(first, jnp.where(free_part, 1.0 / (1.0 + norm), 0.0), last)
        scale_c = scaling(unscaled.u, free_c, previous.scale_c)
        scale_p = scaling(unscaled.v, free_p, previous.scale_p)
        blocks = schur.NormalBlocks(
            u=unscaled.u * scale_c[:, :, None] * scale_c[:, None, :],
            v=unscaled.v * scale_p[:, :, None] * scale_p[:, None, :],
            g_cameras=unscaled.g_cameras * scale_c, g_points=unscaled.g_points * scale_p)
        jc = jc * schur.camera_rows(scale_c, cam_idx, run=run)[:, None, :]
        jp = jp * scale_p[pt_idx][:, None, :]
        return _Linearization(r, jc, jp, blocks, scale_c, scale_p)

    def step(lin, radius):
        diag_c = jnp.clip(jnp.diagonal(lin.blocks.u, axis1=1, axis2=2), lm.MIN_DIAGONAL,
                          lm.MAX_DIAGONAL) / radius
        diag_p = jnp.clip(jnp.diagonal(lin.blocks.v, axis1=1, axis2=2), lm.MIN_DIAGONAL,
                          lm.MAX_DIAGONAL) / radius
        if linear_solver == "dense":
            dc, dp = schur.dense_step(lin.jc, lin.jp, lin.blocks, diag_c, diag_p, cam_idx,
                                      pt_idx, pairs, run=run)
        else:
            dc, dp, _ = schur.pcg_step(lin.jc, lin.jp, lin.blocks, diag_c, diag_p, cam_idx,
                                       pt_idx, maxiter=pcg_maxiter, tol=tolerances[3],
                                       eta=tolerances[4], run=run)
        j_step = schur.camera_apply(lin.jc, dc, cam_idx, run=run) + schur.mat_vec(lin.jp,
                                                                                 dp[pt_idx])
        model_drop = -(jnp.vdot(lin.blocks.g_cameras, dc) + jnp.vdot(lin.blocks.g_points, dp)
                       + 0.5 * jnp.sum(j_step ** 2))
        dx = jnp.concatenate([(lin.scale_c * dc).reshape(-1), (lin.scale_p * dp).reshape(-1)])
        return dx, model_drop

    def gradient_max(lin):  # max |J^T r| in the unscaled parameters, free ones only
        def unscaled(g, s):
            return jnp.where(s > 0, g / jnp.where(s > 0, s, 1.0), 0.0)
        return jnp.maximum(jnp.max(jnp.abs(unscaled(lin.blocks.g_cameras, lin.scale_c))),
                           jnp.max(jnp.abs(unscaled(lin.blocks.g_points, lin.scale_p)),
                                   initial=0.0))

    return lm.StepSolver(linearize=linearize, step=step, gradient_max=gradient_max)


def _zeros_linearization(m, num_cameras, num_points, dtype) -> _Linearization:
    """The loop's carry before the first linearization."""
    def zeros(*shape):
        return jnp.zeros(shape, dtype)
    return _Linearization(
        zeros(m, 2), zeros(m, 2, CAMERA_SIZE), zeros(m, 2, POINT_SIZE),
        schur.NormalBlocks(zeros(num_cameras, CAMERA_SIZE, CAMERA_SIZE),
                           zeros(num_points, POINT_SIZE, POINT_SIZE),
                           zeros(num_cameras, CAMERA_SIZE), zeros(num_points, POINT_SIZE)),
        zeros(num_cameras, CAMERA_SIZE), zeros(num_points, POINT_SIZE))


def _lm(x0, cam_idx, pt_idx, obs, weight, f_scale, loss_code, free, pairs, tolerances, *,
        num_cameras, maxiter, linear_solver, pcg_maxiter):
    """``lm.minimize`` with the Schur step solver. Returns (x (n,), aux: iterations, status,
    max |g| at x)."""
    num_points = (x0.shape[0] - CAMERA_SIZE * num_cameras) // POINT_SIZE
    data = (cam_idx, pt_idx, obs, weight, f_scale, loss_code)
    solver = _schur_solver(data, free, pairs, tolerances, num_cameras=num_cameras,
                           num_points=num_points, linear_solver=linear_solver,
                           pcg_maxiter=pcg_maxiter)
    out = lm.minimize(lambda x: _residuals(x, *data, num_cameras=num_cameras), solver, x0,
                      _zeros_linearization(obs.shape[0], num_cameras, num_points, x0.dtype),
                      tolerances, maxiter=maxiter)
    return out.x, (out.iterations, out.status, solver.gradient_max(out.lin))


@compiler_options.jit(static_argnames=("maxiter", "linear_solver", "pcg_maxiter"))
def _bundle_adjust(cameras, points, cam_idx, pt_idx, obs, weight, free_cameras, free_points,
                   f_scale, loss_code, pairs, tolerances, *, maxiter, linear_solver, pcg_maxiter):
    num_cameras = cameras.shape[0]
    anchor = jnp.concatenate([cameras.reshape(-1), points.reshape(-1)])
    free = jnp.concatenate([free_cameras.reshape(-1), free_points.reshape(-1)])
    options = dict(num_cameras=num_cameras, maxiter=maxiter, linear_solver=linear_solver,
                   pcg_maxiter=pcg_maxiter)

    def optimality(x, anchor, cam_idx, pt_idx, obs, weight, f_scale, loss_code, free, pairs,
                   tolerances):
        held = jnp.where(free, x, anchor)
        g = jax.grad(_cost)(held, cam_idx, pt_idx, obs, weight, f_scale, loss_code,
                            num_cameras=num_cameras)
        return jnp.where(free, g, x - anchor)

    @implicit_diff.custom_root(optimality, has_aux=True, solve=lm.implicit_solve)
    def solve(init, anchor, cam_idx, pt_idx, obs, weight, f_scale, loss_code, free, pairs,
              tolerances):
        x0 = jnp.where(free, init, anchor)
        return _lm(x0, cam_idx, pt_idx, obs, weight, f_scale, loss_code, free, pairs,
                   tolerances, **options)

    x, (iterations, status, gradient) = solve(
        jax.lax.stop_gradient(anchor), anchor, cam_idx, pt_idx, obs, weight, f_scale, loss_code,
        free, pairs, tolerances)
    # the costs outside the solve, so that they carry gradients (one vmapped cost: compiled once)
    data = (cam_idx, pt_idx, obs, weight, f_scale, loss_code)
    initial_cost, final_cost = jax.vmap(lambda v: _cost(v, *data, num_cameras=num_cameras))(
        jnp.stack([anchor, x]))
    out_cameras, out_points = _split(x, num_cameras)
    return BundleResult(
        cameras=out_cameras,
        points=out_points,
        initial_cost=initial_cost,
        final_cost=final_cost,
        iterations=iterations,
        gradient_norm=gradient,
        converged=(status >= 1) & (status <= 3) & jnp.isfinite(final_cost),
        termination=status,
    )


def _prepare(cameras, points, cam_idx, pt_idx, obs, fixed_cameras, fixed_points, f_scale, loss):
    """Validate and convert the inputs (float64, x64 must be on); returns the jitted args."""
    loss_code = _loss_code(loss)
    cameras = jnp.asarray(cameras, jnp.float64)
    points = jnp.asarray(points, jnp.float64)
    obs = jnp.asarray(obs, jnp.float64)
    if cameras.ndim != 2 or cameras.shape[1] != CAMERA_SIZE:
        raise ValueError(f"cameras must be (C, {CAMERA_SIZE}), got shape {cameras.shape}")
    if points.ndim != 2 or points.shape[1] != POINT_SIZE:
        raise ValueError(f"points must be (P, {POINT_SIZE}), got shape {points.shape}")
    m = obs.shape[0]
    if obs.shape != (m, 2) or np.shape(cam_idx) != (m,) or np.shape(pt_idx) != (m,):
        raise ValueError(f"obs must be (M, 2) and cam_idx, pt_idx (M,), got {obs.shape}, "
                         f"{np.shape(cam_idx)}, {np.shape(pt_idx)}")
    for name, idx, count in (("cam_idx", cam_idx, cameras.shape[0]),
                             ("pt_idx", pt_idx, points.shape[0])):
        idx = np.asarray(idx)
        if idx.size and (idx.min() < 0 or idx.max() >= count):
            raise ValueError(f"{name} has values outside [0, {count})")
    if not f_scale > 0:
        raise ValueError(f"f_scale must be positive, got {f_scale}")

    def free_mask(fixed, shape, name):
        if fixed is None:
            return jnp.ones(shape, bool)
        fixed = jnp.asarray(fixed, bool)
        if fixed.shape == shape[:1]:
            fixed = fixed[:, None]
        if fixed.ndim != 2 or fixed.shape[0] != shape[0] or fixed.shape[1] not in (1, shape[1]):
            raise ValueError(f"{name} must be {shape[:1]} or {shape}, got {fixed.shape}")
        return jnp.broadcast_to(~fixed, shape)

    # the observations in camera runs (schur.camera_runs), padded with weight-0 copies
    source, weight = schur.camera_runs(cam_idx, num_cameras=cameras.shape[0])
    cam_idx, pt_idx = np.asarray(cam_idx)[source], np.asarray(pt_idx)[source]
    # a camera or point no observation touches is held (its Hessian rows would be zero)
    seen_c = np.bincount(cam_idx, weights=weight, minlength=cameras.shape[0]) > 0
    seen_p = np.bincount(pt_idx, weights=weight, minlength=points.shape[0]) > 0
    return (cameras, points, jnp.asarray(cam_idx, jnp.int32), jnp.asarray(pt_idx, jnp.int32),
            obs[source], jnp.asarray(weight),
            free_mask(fixed_cameras, cameras.shape, "fixed_cameras") & seen_c[:, None],
            free_mask(fixed_points, points.shape, "fixed_points") & seen_p[:, None],
            jnp.asarray(f_scale, jnp.float64), loss_code)


def _solver_choice(linear_solver, num_cameras, cam_idx, pt_idx, weight, num_points):
    """The linear solver ("dense" or "pcg") and the host-side pairs (None for "pcg").

    cam_idx, pt_idx, weight: (M,) numpy, the observations as ``_prepare`` orders them; the
    pairs leave out the weight-0 padding."""
    if linear_solver not in LINEAR_SOLVERS:
        raise ValueError(f"linear_solver must be one of {LINEAR_SOLVERS}, got {linear_solver!r}")
    if linear_solver == "pcg" or (linear_solver == "auto" and num_cameras > DENSE_MAX_CAMERAS):
        return "pcg", None
    real = np.flatnonzero(weight > 0)
    counts = np.bincount(pt_idx[real], minlength=num_points).astype(np.int64)
    pair_count = int(np.sum(counts * (counts + 1) // 2))
    if linear_solver == "auto" and pair_count > DENSE_MAX_PAIRS_PER_OBSERVATION * len(real):
        return "pcg", None
    pairs = schur.observation_pairs(cam_idx[real], pt_idx[real], num_cameras=num_cameras,
                                    num_points=num_points)
    first, second = real[pairs.first].astype(np.int32), real[pairs.second].astype(np.int32)
    return "dense", schur.Pairs(*(jnp.asarray(a) for a in (first, second, pairs.block,
                                                          pairs.weight)))


def _tolerances(function_tolerance, gradient_tolerance, parameter_tolerance, pcg_tolerance,
                pcg_eta):
    for name, value in (("function_tolerance", function_tolerance),
                        ("gradient_tolerance", gradient_tolerance),
                        ("parameter_tolerance", parameter_tolerance),
                        ("pcg_tolerance", pcg_tolerance), ("pcg_eta", pcg_eta)):
        if not value >= 0:
            raise ValueError(f"{name} must be non-negative, got {value}")
    return jnp.asarray([function_tolerance, gradient_tolerance, parameter_tolerance,
                        pcg_tolerance, pcg_eta], jnp.float64)


def _arguments(cameras, points, cam_idx, pt_idx, obs, *, loss, f_scale, fixed_cameras,
               fixed_points, maxiter, function_tolerance, gradient_tolerance,
               parameter_tolerance, linear_solver, pcg_maxiter, pcg_tolerance, pcg_eta):
    """(jitted positional args, static options) of ``_bundle_adjust``; needs x64 on."""
    if maxiter < 1:
        raise ValueError(f"maxiter must be at least 1, got {maxiter}")
    args = _prepare(cameras, points, cam_idx, pt_idx, obs, fixed_cameras, fixed_points,
                    f_scale, loss)
    solver, pairs = _solver_choice(linear_solver, args[0].shape[0], np.asarray(args[2]),
                                   np.asarray(args[3]), np.asarray(args[5]), args[1].shape[0])
    tolerances = _tolerances(function_tolerance, gradient_tolerance, parameter_tolerance,
                             pcg_tolerance, pcg_eta)
    static = dict(maxiter=int(maxiter), linear_solver=solver, pcg_maxiter=int(pcg_maxiter))
    return args + (pairs, tolerances), static


def bundle_adjust(cameras, points, cam_idx, pt_idx, obs, *, loss="linear", f_scale=1.0,
                  fixed_cameras=None, fixed_points=None, maxiter=50, function_tolerance=1e-6,
                  gradient_tolerance=1e-10, parameter_tolerance=1e-8, linear_solver="auto",
                  pcg_maxiter=50, pcg_tolerance=0.0, pcg_eta=0.1) -> BundleResult:
    """Bundle adjustment of BAL cameras and points (float64; jitted; see the module docstring).

    Args:
      cameras: (C, 9) float [rodrigues (3), t (3), f (px), k1, k2] initial cameras.
      points: (P, 3) float initial world points.
      cam_idx, pt_idx: (M,) int camera and point of each observation (concrete: the dense
        solver lists the observation pairs on the host).
      obs: (M, 2) float observed image points, pixels (BAL frame).
      loss: "linear", "huber" or "cauchy" (SciPy's definitions, per residual component).
      f_scale: inlier scale of the robust loss, pixels (> 0; unused for "linear").
      fixed_cameras: None, (C,) bool (whole cameras) or (C, 9) bool (single parameters) to hold
        at their initial values (exactly).
      fixed_points: None, (P,) bool or (P, 3) bool, likewise.
      maxiter: cap on LM steps, accepted or rejected (Ceres' max_num_iterations, 50).
      function_tolerance: stop when ``|cost change| <= function_tolerance * cost`` (Ceres, 1e-6).
      gradient_tolerance: stop when ``max |J^T r| <= gradient_tolerance`` (Ceres, 1e-10).
      parameter_tolerance: stop when ``||step|| <= parameter_tolerance * (||x|| +
        parameter_tolerance)`` (Ceres, 1e-8).
      linear_solver: "dense" (Cholesky of the reduced camera system), "pcg" (conjugate
        gradients on it, for large problems) or "auto" (module docstring).
      pcg_maxiter, pcg_tolerance, pcg_eta: CG iteration cap (50, not Ceres' 500: decision
        record "Bundle adjustment at scale: per-camera rotation Jacobians, camera runs, Ceres'
        CG rule"), relative residual (0: off, as in Ceres' LM) and forcing ``eta``
        of the quadratic-model rule (Ceres' 0.1; ``schur.pcg_step``) ("pcg" only).
    Returns:
      BundleResult (float64 arrays) with the cost ``0.5 * sum(residuals ** 2)`` (robust: the
      SciPy cost ``0.5 * f_scale**2 * sum(rho)``) before and after.
    Raises:
      ValueError for wrong shapes, indices out of range, an unknown loss or linear solver,
      f_scale <= 0, maxiter < 1 or a negative tolerance.

    The compiled solve depends on (C, P, M), the padded pair count (dense), the loss being
    robust or not (no: the loss is an array) and the static options maxiter, linear_solver and
    pcg_maxiter; tolerances, f_scale and the data do not recompile it.
    """
    options = dict(loss=loss, f_scale=f_scale, fixed_cameras=fixed_cameras,
                   fixed_points=fixed_points, maxiter=maxiter,
                   function_tolerance=function_tolerance, gradient_tolerance=gradient_tolerance,
                   parameter_tolerance=parameter_tolerance, linear_solver=linear_solver,
                   pcg_maxiter=pcg_maxiter, pcg_tolerance=pcg_tolerance, pcg_eta=pcg_eta)
    with jax.enable_x64(True):
        args, static = _arguments(cameras, points, cam_idx, pt_idx, obs, **options)
        return _bundle_adjust(*args, **static)


def timed_bundle_adjust(cameras, points, cam_idx, pt_idx, obs, *, log=None, xla_options=None,
                        **options):
    """``bundle_adjust`` compiled ahead of time, with the compile and the solve timed apart.

    Args and options: as ``bundle_adjust``; log: None or a callable taking a progress message
      (str) before the compile and before the solve; xla_options: None, or XLA compiler options
      for this compile over ``compiler_options.options()`` (benchmarks compare them).
    Returns:
      (BundleResult, compile_seconds, solve_seconds) wall-clock seconds; the solve is the
      compiled call alone, waited on until its results are ready.
    """
    bound = inspect.signature(bundle_adjust).bind(cameras, points, cam_idx, pt_idx, obs, **options)
    bound.apply_defaults()
    named = {k: v for k, v in bound.arguments.items()
             if k not in ("cameras", "points", "cam_idx", "pt_idx", "obs")}
    with jax.enable_x64(True):
        args, static = _arguments(cameras, points, cam_idx, pt_idx, obs, **named)
        log = log or (lambda message: None)
        log(f"compiling bundle adjustment ({len(np.asarray(obs))} observations, "
            f"{static['linear_solver']} Schur solve)...")
        start = time.perf_counter()
        compiled = _bundle_adjust.lower(*args, **static).compile(compiler_options=xla_options)
        compile_seconds = time.perf_counter() - start
        log(f"compiled in {compile_seconds:.1f} s; solving (at most {static['maxiter']} "
            f"LM steps)...")
        start = time.perf_counter()
        result = jax.block_until_ready(compiled(*args))
        return result, compile_seconds, time.perf_counter() - start
