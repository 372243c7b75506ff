"""Bundle adjustment of BAL cameras and points, solved with jaxopt's Levenberg-Marquardt.

The problem: minimize ``0.5 * sum(residuals ** 2)`` (or the robust cost below) over every camera
``(C, 9)`` and point ``(P, 3)`` of a BAL problem (camera model in ``bal.py``). It goes through the
project's one LM wrapper (``lm.solve``, jaxopt) with a matrix-free, structured linear solve:

* The parameter vector is ``z``, a column-scaled copy of ``x = [cameras.ravel(),
  points.ravel()]``: ``x = x0 + s * z`` with ``s_i = 1 / ||J_i||`` at ``x0`` (the Jacobian column
  norms, from 12 forward products with the probes below), the idea of SciPy's ``x_scale="jac"``.
  jaxopt damps with ``mu * I``; in scaled coordinates that is Marquardt's ``mu * diag(J^T J)`` at
  ``x0``, so a focal length (~400 px) and ``k2`` (~1e-13) are damped alike. Held parameters get
  ``s_i = 0`` (exactly fixed, zero Jacobian column), and so do parameters no observation touches.
* jaxopt hands the linear solver only ``matvec(v) = J^T J v`` (at the current, traced
  parameters), ``b``, ``ridge`` and ``init``. Each residual depends on one camera and one point,
  so the 9 camera columns of J can be probed together, and the 3 point columns too: 12 products
  ``matvec(probe)`` give every 9x9 camera block ``U_c`` and 3x3 point block ``V_p`` of ``J^T J``
  exactly. The solver eliminates the points (Schur complement ``S = U - W V^-1 W^T``, ``W`` the
  camera-point coupling) and solves the reduced camera system by preconditioned conjugate
  gradients, applying ``S`` implicitly as two ``matvec``s (``W^T x = matvec([x, 0])``,
  ``W y = matvec([0, y])``), preconditioned by the camera blocks ``(U_c + ridge I)^-1``; the
  points follow by back-substitution (``W^T x`` is accumulated in the CG loop). CG stops at the
  relative residual ``min(cg_tol, sqrt(||b||))`` (a forcing sequence: cheap inexact steps far
  from the optimum, superlinear convergence near it) or after ``cg_maxiter`` iterations, and
  always starts from zero (jaxopt's ``init`` is the negated previous step; it is ignored).
  Nothing is materialized beyond the blocks: memory is O(n), no (n, n) matrix, no dense
  Jacobian. XLA hoists the linearization out of the CG loop, so an in-loop product costs about a
  third of a standalone ``matvec`` (measured on ladybug).
* The same probes give the diagonal of ``J^T J`` for jaxopt's initial damping
  (``lm.solve(jtj_diag=...)``); jaxopt's own would take n products and an (n, n) identity.
* Why not a hand-written LM loop with an explicit per-observation Jacobian: jaxopt's loop works
  here, the structured solve fits its ``solver`` hook, and on ladybug it is far below SciPy's
  time (benchmarks/bundle_adjustment_vs_scipy.py), so the project keeps its one LM.

Robust losses (SciPy's ``least_squares`` definitions, applied to each residual component): with
``z = (f / f_scale) ** 2`` the cost is ``0.5 * f_scale**2 * sum(rho(z))``, ``rho(z) = z``
(linear), ``z if z <= 1 else 2 sqrt(z) - 1`` (huber), ``log1p(z)`` (cauchy). LM runs on the
rewritten residuals ``f * sqrt(rho(z) / z)``, whose half sum of squares is exactly that cost
(so its gradient is the robust gradient; the Gauss-Newton model differs from SciPy's Triggs
correction, the minimized function does not).
"""
from __future__ import annotations

import functools
import inspect
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.calibration import lm
from jvtrack.calibration.bal import CAMERA_SIZE, POINT_SIZE, bal_residuals

LOSSES = ("linear", "huber", "cauchy")


class BundleResult(NamedTuple):
    cameras: jax.Array  # (C, 9) float64 adjusted BAL cameras
    points: jax.Array  # (P, 3) float64 adjusted points
    initial_cost: jax.Array  # () float64 cost at the input (robust cost when a loss is set)
    final_cost: jax.Array  # () float64 cost at the result
    iterations: jax.Array  # () int LM iterations run
    gradient_norm: jax.Array  # () ||J^T r|| in column-scaled coordinates (pixels) at the result
    converged: jax.Array  # () bool gradient_norm <= tol within maxiter, costs finite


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


def _residuals(z, x0, scale, cam_idx, pt_idx, obs, f_scale, loss_code, *, num_cameras):
    """Flat (2M,) robust residuals of the scaled parameters z (n,); x = x0 + scale * z."""
    x = x0 + scale * z
    split = CAMERA_SIZE * num_cameras
    cameras = x[:split].reshape(num_cameras, CAMERA_SIZE)
    points = x[split:].reshape(-1, POINT_SIZE)
    raw = bal_residuals(cameras, points, cam_idx, pt_idx, obs).reshape(-1)
    return _robust(raw, f_scale, loss_code)


def _probes(n, *, num_cameras):
    """(12, n) 0/1 probes: probe k < 9 sets component k of every camera, probes 9..11 component
    k - 9 of every point. Cameras never share a residual, nor do points: the columns of J in
    one probe touch disjoint residuals."""
    split = CAMERA_SIZE * num_cameras
    i = jnp.arange(n)
    component = jnp.where(i < split, i % CAMERA_SIZE, CAMERA_SIZE + (i - split) % POINT_SIZE)
    probes = component[None, :] == jnp.arange(CAMERA_SIZE + POINT_SIZE)[:, None]
    return probes.astype(jnp.result_type(float))


def _probe_blocks(matvec, n, *, num_cameras):
    """Camera blocks (C, 9, 9) and point blocks (P, 3, 3) of the block-structured ``J^T J``.

    ``matvec``: v (n,) -> J^T J v. The camera part of ``matvec(probe k)`` is column k of every
    camera block ``U_c`` (see ``_probes``); likewise for the point blocks ``V_p``.
    """
    split = CAMERA_SIZE * num_cameras
    out = jax.vmap(matvec)(_probes(n, num_cameras=num_cameras))  # (12, n)
    u = out[:CAMERA_SIZE, :split].reshape(CAMERA_SIZE, num_cameras, CAMERA_SIZE)
    v = out[CAMERA_SIZE:, split:].reshape(POINT_SIZE, -1, POINT_SIZE)
    return jnp.transpose(u, (1, 2, 0)), jnp.transpose(v, (1, 2, 0))  # [c, row, probe]


def _column_norms_sq(linear_residuals, n, cam_idx, pt_idx, *, num_cameras):
    """Squared column norms of J (n,), from 12 forward products J @ probe.

    ``linear_residuals``: v (n,) -> J v (2M,). Row pair m of ``J @ probe k`` holds the single
    column entry of observation m's camera (k < 9) or point, so summing squares per camera or
    point gives the column norms.
    """
    products = jax.vmap(linear_residuals)(_probes(n, num_cameras=num_cameras))  # (12, 2M)
    per_obs = jnp.sum(products.reshape(products.shape[0], -1, 2) ** 2, axis=-1).T  # (M, 12)
    cams = jax.ops.segment_sum(per_obs[:, :CAMERA_SIZE], cam_idx, num_segments=num_cameras)
    points = jax.ops.segment_sum(per_obs[:, CAMERA_SIZE:], pt_idx,
                                 num_segments=(n - CAMERA_SIZE * num_cameras) // POINT_SIZE)
    return jnp.concatenate([cams.reshape(-1), points.reshape(-1)])


def _jtj_diagonal(matvec, n, *, num_cameras):
    """diag(J^T J) (n,) from the 12 block probes."""
    u, v = _probe_blocks(matvec, n, num_cameras=num_cameras)
    return jnp.concatenate([jnp.diagonal(u, axis1=1, axis2=2).reshape(-1),
                            jnp.diagonal(v, axis1=1, axis2=2).reshape(-1)])


def _schur_solve(matvec, b, ridge, init=None, *, num_cameras, cg_maxiter, cg_tol):
    """Solve ``(J^T J + ridge I) x = b`` by eliminating the points (see the module docstring).

    The callable jaxopt's LM calls as ``solver(matvec, b, ridge=..., init=...)``; ``init`` is
    ignored (CG starts at zero, so each step is a descent direction).
    """
    del init
    n = b.shape[0]
    split = CAMERA_SIZE * num_cameras
    u, v = _probe_blocks(matvec, n, num_cameras=num_cameras)
    u_inv = jnp.linalg.inv(u + ridge * jnp.eye(CAMERA_SIZE, dtype=b.dtype))
    v_inv = jnp.linalg.inv(v + ridge * jnp.eye(POINT_SIZE, dtype=b.dtype))
    zero_cams = jnp.zeros(split, b.dtype)
    zero_points = jnp.zeros(n - split, b.dtype)

    def points_solve(y):  # (V + ridge I)^-1 y over the point part
        return jnp.einsum("pij,pj->pi", v_inv, y.reshape(-1, POINT_SIZE)).reshape(-1)

    def precondition(r):
        return jnp.einsum("cij,cj->ci", u_inv, r.reshape(num_cameras, CAMERA_SIZE)).reshape(-1)

    b_cams, b_points = b[:split], b[split:]
    rhs = b_cams - matvec(jnp.concatenate([zero_cams, points_solve(b_points)]))[:split]
    # forcing sequence min(cg_tol, sqrt(||g||)) (Nocedal & Wright, Algorithm 7.1): inexact steps
    # far from the optimum, superlinear convergence near it
    stop = jnp.minimum(cg_tol, jnp.sqrt(jnp.linalg.norm(b))) * jnp.linalg.norm(rhs)

    def keep_going(carry):
        k, r = carry[0], carry[2]
        return (k < cg_maxiter) & (jnp.linalg.norm(r) > stop)

    def cg_step(carry):
        k, x, r, p, rz, wt_x = carry
        first = matvec(jnp.concatenate([p, zero_points]))  # [U p, W^T p]
        coupled = matvec(jnp.concatenate([zero_cams, points_solve(first[split:])]))[:split]
        sp = first[:split] + ridge * p - coupled  # S p, S = U + ridge I - W (V + ridge I)^-1 W^T
        alpha = rz / (p @ sp)
        r = r - alpha * sp
        z = precondition(r)
        rz_next = r @ z
        # W^T x is accumulated alongside x, so the back-substitution needs no further product
        return (k + 1, x + alpha * p, r, z + (rz_next / rz) * p, rz_next,
                wt_x + alpha * first[split:])

    z0 = precondition(rhs)
    _, x_cams, _, _, _, wt_x = jax.lax.while_loop(
        keep_going, cg_step, (jnp.asarray(0), jnp.zeros_like(rhs), rhs, z0, rhs @ z0,
                              jnp.zeros_like(b_points)))
    return jnp.concatenate([x_cams, points_solve(b_points - wt_x)])


@functools.partial(jax.jit, static_argnames=("maxiter", "tol", "damping", "cg_maxiter", "cg_tol"))
def _bundle_adjust(cameras, points, cam_idx, pt_idx, obs, free_cameras, free_points, f_scale,
                   loss_code, *, maxiter, tol, damping, cg_maxiter, cg_tol):
    num_cameras = cameras.shape[0]
    residual_fn = functools.partial(_residuals, num_cameras=num_cameras)
    x0 = jnp.concatenate([cameras.reshape(-1), points.reshape(-1)])
    n = x0.shape[0]
    ones, zeros = jnp.ones_like(x0), jnp.zeros_like(x0)
    data = (cam_idx, pt_idx, obs, f_scale, loss_code)
    _, linearized = jax.linearize(lambda z: residual_fn(z, x0, ones, *data), zeros)
    column_sq = _column_norms_sq(linearized, n, cam_idx, pt_idx, num_cameras=num_cameras)
    free = jnp.concatenate([free_cameras.reshape(-1), free_points.reshape(-1)])
    observed = column_sq > 0
    scale = jnp.where(free & observed, jax.lax.rsqrt(jnp.where(observed, column_sq, 1.0)), 0.0)

    initial = residual_fn(zeros, x0, scale, *data)
    result = lm.solve(
        residual_fn, zeros, x0, scale, *data,
        maxiter=maxiter, tol=tol, damping=damping, stop_criterion="grad-l2-norm",
        solver=functools.partial(_schur_solve, num_cameras=num_cameras,
                                 cg_maxiter=cg_maxiter, cg_tol=cg_tol),
        materialize_jac=False,
        jtj_diag=functools.partial(_jtj_diagonal, n=n, num_cameras=num_cameras),
        implicit_solve="cg",
    )
    x = x0 + scale * result.params
    split = CAMERA_SIZE * num_cameras
    return BundleResult(
        cameras=x[:split].reshape(cameras.shape),
        points=x[split:].reshape(points.shape),
        initial_cost=0.5 * jnp.sum(initial ** 2),
        final_cost=result.cost,
        iterations=result.iterations,
        gradient_norm=result.gradient_norm,
        converged=result.converged,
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

    return (cameras, points, jnp.asarray(cam_idx, jnp.int32), jnp.asarray(pt_idx, jnp.int32),
            obs, free_mask(fixed_cameras, cameras.shape, "fixed_cameras"),
            free_mask(fixed_points, points.shape, "fixed_points"),
            jnp.asarray(f_scale, jnp.float64), loss_code)


def bundle_adjust(cameras, points, cam_idx, pt_idx, obs, *, loss="linear", f_scale=1.0,
                  fixed_cameras=None, fixed_points=None, maxiter=20, tol=1e-6, damping=1e-4,
                  cg_maxiter=50, cg_tol=0.1) -> BundleResult:
    """Bundle adjustment of BAL cameras and points (float64; jitted; see the module docstring).

    Args:
      cameras: (C, 9) float [rodrigues (3), t (3), f (px), k1, k2] initial cameras.
      points: (P, 3) float initial world points.
      cam_idx, pt_idx: (M,) int camera and point of each observation.
      obs: (M, 2) float observed image points, pixels (BAL frame).
      loss: "linear", "huber" or "cauchy" (SciPy's definitions, per residual component).
      f_scale: inlier scale of the robust loss, pixels (> 0; unused for "linear").
      fixed_cameras: None, (C,) bool (whole cameras) or (C, 9) bool (single parameters) to hold
        at their initial values (exactly).
      fixed_points: None, (P,) bool or (P, 3) bool, likewise.
      maxiter: LM iteration cap; tol: stop when the column-scaled gradient norm ``||J^T r||``
        (pixels) is at most tol; damping: initial LM damping relative to the largest diagonal
        of J^T J (1 after column scaling).
      cg_maxiter, cg_tol: iteration cap and relative residual of the reduced camera solve.
    Returns:
      BundleResult (float64 arrays) with the cost ``0.5 * sum(residuals ** 2)`` (robust: the
      SciPy cost ``0.5 * f_scale**2 * sum(rho)``) before and after.
    Raises:
      ValueError for wrong shapes, indices out of range, an unknown loss or f_scale <= 0.
    """
    with jax.enable_x64(True):
        args = _prepare(cameras, points, cam_idx, pt_idx, obs, fixed_cameras, fixed_points,
                        f_scale, loss)
        return _bundle_adjust(*args, maxiter=maxiter, tol=tol, damping=damping,
                              cg_maxiter=cg_maxiter, cg_tol=cg_tol)


def timed_bundle_adjust(cameras, points, cam_idx, pt_idx, obs, *, log=None, **options):
    """``bundle_adjust`` compiled ahead of time, with the compile and the solve timed apart.

    Args and options: as ``bundle_adjust``; log: None or a callable taking a progress message
      (str) before the compile and before the solve.
    Returns:
      (BundleResult, compile_seconds, solve_seconds) wall-clock seconds; the solve is the
      compiled call alone, waited on until its results are ready.
    """
    bound = inspect.signature(bundle_adjust).bind(cameras, points, cam_idx, pt_idx, obs, **options)
    bound.apply_defaults()
    a = bound.arguments
    static = {name: a[name] for name in ("maxiter", "tol", "damping", "cg_maxiter",
                                         "cg_tol")}
    with jax.enable_x64(True):
        args = _prepare(cameras, points, cam_idx, pt_idx, obs, a["fixed_cameras"],
                        a["fixed_points"], a["f_scale"], a["loss"])
        log = log or (lambda message: None)
        log(f"compiling bundle adjustment ({len(np.asarray(obs))} observations)...")
        start = time.perf_counter()
        compiled = _bundle_adjust.lower(*args, **static).compile()
        compile_seconds = time.perf_counter() - start
        log(f"compiled in {compile_seconds:.1f} s; solving (at most {static['maxiter']} "
            f"LM iterations)...")
        start = time.perf_counter()
        result = jax.block_until_ready(compiled(*args))
        return result, compile_seconds, time.perf_counter() - start
