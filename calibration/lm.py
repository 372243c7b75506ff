"""Levenberg-Marquardt for the dense calibration problems, and the trust-region rules it shares
with bundle adjustment.

Everything in ``jvtrack.calibration`` that solves a small nonlinear least-squares problem (mono
and stereo calibration, camera registration, triangulation, the table pose) goes through
``solve``: Ceres' trust-region Levenberg-Marquardt (as ``bundle.py`` for the large sparse
problem) in one ``lax.while_loop``. Each trip relinearizes if the last step was accepted, checks
the gradient, then solves ``(J^T J + D / radius) dx = -J^T r`` with ``D = clip(diag(J^T J),
1e-6, 1e32)`` by Cholesky and keeps the step if the cost drops by more than 1e-3 of the model's
predicted drop (``trust_region_update``).

Why not jaxopt's ``LevenbergMarquardt`` (measured on mono calibration of the 13 left views of
OpenCV's 9x6 sample, 1,404 residuals, 87 unknowns, this 2-core CPU; ``python
benchmarks/calibration_vs_opencv.py``): it forms the Jacobian by ``jax.jacfwd`` over all 87
unknowns (3.8 ms, 30 times the residual), although each view's residuals depend on 15 of them,
and it evaluates the residual and gradient on both branches of its gain test. ``solve`` takes
the normal equations from the caller's ``linearize``: ``shared_and_views`` builds them from
per-view Jacobian blocks, ``dense_linearization`` by ``jax.jacfwd`` for problems without such
structure. jaxopt stays for the gradients: ``jaxopt.implicit_diff.custom_root`` differentiates
the optimum through ``J^T r = 0``, so gradients (reverse mode: ``jax.grad``, ``jax.vjp``) reach
every array of ``args``; arrays must come through ``args``, not closures.

Stopping (Ceres' rules, tighter defaults: calibration is compared with OpenCV to 1e-10):
``max |J^T r| <= gradient_tolerance`` (1e-10), ``||dx|| <= parameter_tolerance * (||x|| +
parameter_tolerance)`` (1e-12), ``|cost change| <= function_tolerance * cost`` (0: off), or
``maxiter`` steps, accepted or not. Failure is data (``converged``), never an exception.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jaxopt import implicit_diff, linear_solve

TERMINATIONS = ("running", "function_tolerance", "gradient_tolerance", "parameter_tolerance",
                "max_iterations", "no_progress")
MIN_RELATIVE_DECREASE = 1e-3  # Ceres' min_relative_decrease
INITIAL_RADIUS, MAX_RADIUS, MIN_RADIUS = 1e4, 1e16, 1e-32  # Ceres' trust region defaults
MIN_DIAGONAL, MAX_DIAGONAL = 1e-6, 1e32  # Ceres' min_lm_diagonal, max_lm_diagonal
IMPLICIT_DENSE_MAX = 3000  # gradients: dense Hessian solve up to this many unknowns


class LMResult(NamedTuple):
    """Result of ``solve``. Scalars are 0-d arrays (vmap gives them a leading axis)."""

    params: jax.Array  # (n,) parameters at the last accepted iterate
    cost: jax.Array  # () 0.5 * sum(residual**2) at params
    residual: jax.Array  # (m,) residual_fn(params, *args)
    iterations: jax.Array  # () int, LM steps tried (accepted or rejected)
    gradient_norm: jax.Array  # () ||J^T r||_2 at params
    converged: jax.Array  # () bool, a tolerance was met within maxiter
    termination: jax.Array  # () int index into TERMINATIONS
    linearization: Linearization  # at params, for ``covariance``; not differentiated


class Linearization(NamedTuple):
    """The Gauss-Newton model of ``0.5 * ||r(x)||^2`` at one x."""

    residual: jax.Array  # (m,) r(x)
    jtj: jax.Array  # (n, n) J^T J
    gradient: jax.Array  # (n,) J^T r


def dense_linearization(residual_fn: Callable[..., jax.Array]) -> Callable[..., Linearization]:
    """``linearize(x, *args) -> Linearization`` with the dense Jacobian of ``jax.jacfwd``."""
    def linearize(x, *args):
        residual = residual_fn(x, *args)
        jac = jax.jacfwd(residual_fn)(x, *args)
        return Linearization(residual, jac.T @ jac, jac.T @ residual)
    return linearize


def shared_and_views(residual: jax.Array, j_shared: jax.Array, j_views: jax.Array
                     ) -> Linearization:
    """The normal equations of V residual blocks that share S parameters and each own P.

    residual: (V, k) view v's residuals; j_shared: (V, k, S) their Jacobian in the shared
    parameters; j_views: (V, k, P) in view v's own. The unknowns are ordered [shared (S),
    view 0 (P), view 1 (P), ...]; J^T J is assembled from the blocks (S x S summed over views,
    S x P and P x P per view), without forming the (V k, S + V P) Jacobian.
    """
    v, _, s = j_shared.shape
    p = j_views.shape[-1]
    a_ss = jnp.einsum("vki,vkj->ij", j_shared, j_shared)
    a_sp = jnp.einsum("vki,vkj->ivj", j_shared, j_views).reshape(s, v * p)
    a_pp = jnp.einsum("vki,vkj->vij", j_views, j_views)
    a_pp = (a_pp[:, :, None, :] * jnp.eye(v, dtype=a_pp.dtype)[:, None, :, None])
    jtj = jnp.block([[a_ss, a_sp], [a_sp.T, a_pp.reshape(v * p, v * p)]])
    gradient = jnp.concatenate([jnp.einsum("vki,vk->i", j_shared, residual),
                                jnp.einsum("vki,vk->vi", j_views, residual).reshape(-1)])
    return Linearization(residual.reshape(-1), jtj, gradient)


def trust_region_update(radius, nu, cost, drop, model_drop, step, x, iteration, tolerances,
                        *, maxiter):
    """Ceres' LM acceptance test, radius update and stopping rules after one tried step.

    radius, nu: () the trust region and its decrease factor; cost: () before the step; drop: ()
    the cost's drop at the candidate (NaN if it is not finite); model_drop: () the Gauss-Newton
    model's predicted drop; step: (n,) the step
    tried from x (n,); iteration: () int steps tried before this one; tolerances: (3,)
    [function, gradient (unused here), parameter]. Returns (accepted () bool, radius, nu,
    status () int index into TERMINATIONS, 0 while running).
    """
    ftol, ptol = tolerances[0], tolerances[2]
    finite = jnp.isfinite(drop) & jnp.isfinite(model_drop) & jnp.all(jnp.isfinite(step))
    rho = drop / jnp.where(model_drop > 0, model_drop, 1.0)
    accepted = finite & (model_drop > 0) & (rho > MIN_RELATIVE_DECREASE)
    radius = jnp.where(
        accepted,
        jnp.minimum(radius / jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), MAX_RADIUS),
        radius / nu)
    iteration = iteration + 1
    status = jnp.select(
        [finite & (jnp.abs(drop) <= ftol * cost),
         finite & (jnp.linalg.norm(step) <= ptol * (jnp.linalg.norm(x) + ptol)),
         radius < MIN_RADIUS,
         iteration >= maxiter],
        [1, 3, 5, 4], 0)
    return accepted, radius, jnp.where(accepted, 2.0, 2.0 * nu), status


def implicit_solve(matvec, b):
    """The linear solve of implicit differentiation, ``A u = b`` with ``A`` the Hessian of the
    cost. Dense LU up to ``IMPLICIT_DENSE_MAX`` unknowns: calibration Hessians mix focal
    lengths (~500 px) with distortion (~1e-2), and unpreconditioned CG does not converge on
    them; CG beyond (large bundle problems, then only as accurate as CG gets)."""
    n = b.shape[0]
    if n <= IMPLICIT_DENSE_MAX:
        return jnp.linalg.solve(jax.vmap(matvec)(jnp.eye(n, dtype=b.dtype)).T, b)
    return linear_solve.solve_cg(matvec, b, maxiter=10 * n)


class _State(NamedTuple):
    x: jax.Array
    cost: jax.Array
    lin: Linearization  # at x unless stale
    stale: jax.Array
    radius: jax.Array
    nu: jax.Array
    iteration: jax.Array
    status: jax.Array


def _cost(residual_fn, x, *args):
    return 0.5 * jnp.sum(residual_fn(x, *args) ** 2)


def _lm(residual_fn, linearize, x0, args, tolerances, maxiter):
    """The loop of the module docstring: (x, (iterations, status, linearization at x))."""
    def relinearize(state):  # the cost too: no separate residual evaluation before the loop
        lin = linearize(state.x, *args)
        return lin, 0.5 * jnp.sum(lin.residual**2)

    def try_step(state):
        lin = state.lin
        damping = jnp.clip(jnp.diagonal(lin.jtj), MIN_DIAGONAL, MAX_DIAGONAL) / state.radius
        factor = jax.scipy.linalg.cho_factor(lin.jtj + jnp.diag(damping))
        step = -jax.scipy.linalg.cho_solve(factor, lin.gradient)
        new_residual = residual_fn(state.x + step, *args)
        new_cost = 0.5 * jnp.sum(new_residual**2)
        # the drop from the residuals' differences, not as cost - new_cost: near the optimum the
        # two costs agree to their last digits and their difference is rounding (1e-13 of the
        # cost), which rejected good steps until the step tolerance stopped the LM short
        # (non-finite whenever new_cost is: trust_region_update rejects the step then)
        drop = -0.5 * jnp.sum((new_residual - lin.residual) * (new_residual + lin.residual))
        model_drop = -(jnp.vdot(lin.gradient, step) + 0.5 * jnp.vdot(step, lin.jtj @ step))
        accepted, radius, nu, status = trust_region_update(
            state.radius, state.nu, state.cost, drop, model_drop, step, state.x,
            state.iteration, tolerances, maxiter=maxiter)
        return state._replace(
            x=jnp.where(accepted, state.x + step, state.x),
            cost=jnp.where(accepted, new_cost, state.cost), stale=accepted, radius=radius,
            nu=nu, iteration=state.iteration + 1, status=status)

    def body(state):
        lin, cost = jax.lax.cond(state.stale, relinearize, lambda s: (s.lin, s.cost), state)
        small = jnp.max(jnp.abs(lin.gradient)) <= tolerances[1]
        state = state._replace(lin=lin, cost=cost, stale=jnp.asarray(False),
                               status=jnp.where((state.status == 0) & small, 2, state.status))
        return jax.lax.cond(state.status == 0, try_step, lambda s: s, state)

    shapes = jax.eval_shape(linearize, x0, *args)
    zeros = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)
    dtype = x0.dtype
    state = _State(x0, jnp.asarray(jnp.inf, dtype), zeros, jnp.asarray(True),
                   jnp.asarray(INITIAL_RADIUS, dtype), jnp.asarray(2.0, dtype), jnp.asarray(0),
                   jnp.asarray(0))
    # runs once more after a stop to relinearize, so the gradient is that of the result
    state = jax.lax.while_loop(lambda s: (s.status == 0) | s.stale, body, state)
    return state.x, (state.iteration, state.status, state.lin)


def solve(
    residual_fn: Callable[..., jax.Array],
    x0: jax.Array,
    *args,
    linearize: Callable[..., Linearization] | None = None,
    maxiter: int = 100,
    gradient_tolerance: float = 1e-10,
    parameter_tolerance: float = 1e-12,
    function_tolerance: float = 0.0,
) -> LMResult:
    """Minimize ``0.5 * ||residual_fn(x, *args)||^2`` over x (module docstring).

    residual_fn: pure ``(x (n,), *args) -> (m,)``; every array it needs must come through
      ``args`` (not a closure) for gradients w.r.t. them to be correct.
    x0: (n,) initial parameters (float64 recommended; the dtype is kept).
    args: arrays (or pytrees of arrays) passed positionally to residual_fn and linearize.
    linearize: ``(x, *args) -> Linearization`` of the same residuals (``shared_and_views`` for
      block structure); default ``dense_linearization(residual_fn)``.
    maxiter: cap on steps tried (a static int). Tolerances: module docstring (traced: changing
      them does not recompile).

    Returns an ``LMResult``; ``converged`` is False at the cap, without progress, or on a
    non-finite cost.
    """
    linearize = linearize or dense_linearization(residual_fn)
    tolerances = jnp.asarray([function_tolerance, gradient_tolerance, parameter_tolerance],
                             x0.dtype)

    # the tolerances go through positionally too: custom_root cannot close over a traced array
    def optimality(x, tolerances, *args):
        return jax.grad(_cost, argnums=1)(residual_fn, x, *args)

    @implicit_diff.custom_root(optimality, has_aux=True, solve=implicit_solve)
    def run(init, tolerances, *args):
        return _lm(residual_fn, linearize, init, args, tolerances, maxiter)

    params, (iterations, status, lin) = run(jax.lax.stop_gradient(x0), tolerances, *args)
    # custom_root passes no gradient to its auxiliary outputs: say so rather than give zeros
    lin = jax.lax.stop_gradient(lin)
    residual = residual_fn(params, *args)
    cost = 0.5 * jnp.sum(residual**2)
    return LMResult(
        params=params,
        cost=cost,
        residual=residual,
        iterations=iterations,
        gradient_norm=jnp.linalg.norm(lin.gradient),
        converged=(status >= 1) & (status <= 3) & jnp.isfinite(cost),
        termination=status,
        linearization=lin,
    )


def null_vector(a: jax.Array) -> jax.Array:
    """Homogeneous linear least squares: the unit x (n,) minimizing ||a x|| for a (m, n).

    The last right singular vector (via SVD; rows are zero-padded to n when m < n, so an
    exactly determined system still gives its null vector). Sign arbitrary.
    """
    m, n = a.shape
    if m < n:
        a = jnp.concatenate([a, jnp.zeros((n - m, n), a.dtype)], axis=0)
    return jnp.linalg.svd(a, full_matrices=False)[2][-1]


def covariance(lin: Linearization, size: int, *, view_size: int | None = None) -> jax.Array:
    """The leading (size, size) block of the covariance ``(J^T J)^-1 * s^2`` at an optimum.

    lin: the linearization at the optimum (``LMResult.linearization``, which carries no
    gradient: the covariance is a constant under ``jax.grad``); size: how many leading
    parameters to return the covariance of; view_size: None, or P when the parameters after
    the first ``size`` are views of P each that only the leading ones couple (the layout of
    ``shared_and_views``): they are eliminated by the Schur complement, ``cov = (A_ss - A_sp
    A_pp^-1 A_ps)^-1 s^2`` with A_pp block-diagonal, instead of inverting J^T J whole (XLA:CPU
    solves 48 or more right-hand sides ~60x slower than 24). ``s^2 = sum(r^2) / (m - n)`` is
    the residual variance (m residuals, n parameters), so the result is in squared parameter
    units. A rank-deficient J (gauge freedom, degenerate views) gives inf/nan entries rather
    than an exception.
    """
    m, n = lin.residual.shape[0], lin.jtj.shape[0]
    variance = jnp.sum(lin.residual**2) / max(m - n, 1)
    if view_size is None:
        return jnp.linalg.inv(lin.jtj)[:size, :size] * variance
    a_ss = lin.jtj[:size, :size]
    v = (n - size) // view_size
    a_sp = lin.jtj[:size, size:].reshape(size, v, view_size)
    a_pp = jnp.einsum("aiaj->aij", lin.jtj[size:, size:].reshape(v, view_size, v, view_size))
    reduced = a_ss - jnp.einsum("ivp,vpq,jvq->ij", a_sp, jnp.linalg.inv(a_pp), a_sp)
    return jnp.linalg.inv(reduced) * variance
