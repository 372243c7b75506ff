"""Ceres' trust-region Levenberg-Marquardt: one loop, with the step solver as the part that varies.

``minimize`` is the loop (one ``lax.while_loop``), shared by every in-house solve: the small
dense problems through ``solve`` (camera registration, triangulation, the table pose) and bundle
adjustment (``bundle.py``, with a Schur step). As optimistix separates a descent from its
search, a ``StepSolver`` holds what depends on the problem's structure (how to linearize, how
to solve the damped normal equations, how to measure the gradient) and the loop holds what does
not: the trust region, the acceptance test and the stopping rules. ``dense_cholesky`` is the
step solver of the dense problems; ``bundle.py`` builds the dense-Schur and Schur-Jacobi PCG
ones (``schur.dense_step``, ``schur.pcg_step``).

One trip of the loop relinearizes if the last step was accepted, checks the gradient, then
asks the step solver for the step ``dx`` of ``(J^T J + D / radius) dx = -J^T r`` (``D =
clip(diag(J^T J), 1e-6, 1e32)``, Ceres' ``min_lm_diagonal`` and ``max_lm_diagonal``) and for the
Gauss-Newton model's predicted drop ``-(g^T dx + 0.5 |J dx|^2)``. The actual drop is computed
from the residuals at x and at the candidate as ``-0.5 sum((r' - r) (r' + r))``, which equals
``cost - cost'`` but keeps its digits when the two costs agree to rounding near the optimum
(their difference would then be noise of the cost's last digits). The step is accepted when
``rho = actual / predicted > 1e-3`` (Ceres' ``min_relative_decrease``): then ``radius /=
max(1/3, 1 - (2 rho - 1)^3)`` and the Jacobian is recomputed; on rejection ``radius /= nu``,
``nu *= 2`` and the same linearization is solved again (``trust_region_update``).

Stopping (Ceres' rules): ``|actual drop| <= function_tolerance * cost``, ``max |J^T r| <=
gradient_tolerance``, ``||dx|| <= parameter_tolerance * (||x|| + parameter_tolerance)``, the
trust region shrinking below 1e-32 (no progress), or ``maxiter`` steps tried, accepted or not.
Failure is data (``converged``), never an exception. The loop is not differentiated: ``solve``
and ``bundle.py`` differentiate the optimum implicitly (``jaxopt.implicit_diff.custom_root``,
reverse mode) through its optimality condition ``J^T r = 0``.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jaxopt import implicit_diff, linear_solve

TERMINATIONS = ("running", "function_tolerance", "gradient_tolerance", "parameter_tolerance",
                "max_iterations", "no_progress")
MIN_RELATIVE_DECREASE = 1e-3  # Ceres' min_relative_decrease
INITIAL_RADIUS, MAX_RADIUS, MIN_RADIUS = 1e4, 1e16, 1e-32  # Ceres' trust region defaults
MIN_DIAGONAL, MAX_DIAGONAL = 1e-6, 1e32  # Ceres' min_lm_diagonal, max_lm_diagonal
IMPLICIT_DENSE_MAX = 3000  # gradients: dense Hessian solve up to this many unknowns


class StepSolver(NamedTuple):
    """The problem-specific half of ``minimize``. ``lin`` is any pytree of arrays with a
    ``residual`` field (the residuals at the linearization point, any shape)."""

    # (x (n,), previous lin, first () bool: no linearization before) -> lin at x
    linearize: Callable[[jax.Array, Any, jax.Array], Any]
    # (lin, radius ()) -> (dx (n,) the damped step, () the model's predicted cost drop)
    step: Callable[[Any, jax.Array], tuple[jax.Array, jax.Array]]
    # lin -> () max |J^T r| over the free parameters, in the parameters' units
    gradient_max: Callable[[Any], jax.Array]


class LoopResult(NamedTuple):
    x: jax.Array  # (n,) the last accepted iterate
    iterations: jax.Array  # () int steps tried (accepted or rejected, as Ceres counts)
    status: jax.Array  # () int index into TERMINATIONS
    lin: Any  # the step solver's linearization at x


def trust_region_update(radius, nu, cost, drop, model_drop, step, x, iteration, tolerances,
                        *, maxiter):
    """Ceres' LM acceptance test, radius update and stopping rules after one tried step.

    radius, nu: () the trust region and its decrease factor; cost: () before the step; drop: ()
    the actual cost drop at the candidate (NaN if it is not finite); model_drop: () the
    Gauss-Newton model's predicted drop; step: (n,) the step tried from x (n,); iteration: ()
    int steps tried before this one; tolerances: (3,) or longer [function, gradient (unused
    here), parameter, ...]. Returns (accepted () bool, radius, nu, status () int index into
    TERMINATIONS, 0 while running).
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


class _State(NamedTuple):
    x: jax.Array
    cost: jax.Array
    lin: Any  # at x unless stale
    stale: jax.Array  # x moved since lin was computed
    radius: jax.Array
    nu: jax.Array  # Ceres' decrease factor
    iteration: jax.Array
    status: jax.Array  # index into TERMINATIONS


def minimize(residual_fn: Callable[[jax.Array], jax.Array], solver: StepSolver, x0: jax.Array,
             lin0: Any, tolerances: jax.Array, *, maxiter: int) -> LoopResult:
    """Minimize ``0.5 * sum(residual_fn(x) ** 2)`` from x0 (module docstring).

    residual_fn: ``x (n,) -> r`` (the shape of ``lin.residual``); solver: the ``StepSolver``;
    x0: (n,) start; lin0: a linearization of the right shapes and dtypes (zeros), the loop's
    carry before the first relinearization; tolerances: (3,) or longer [function, gradient,
    parameter, ...] (traced); maxiter: static cap on steps tried. The loop runs once more after
    a stop to relinearize, so that ``LoopResult.lin`` (and its gradient) is that of the result.
    """
    def relinearize(state):  # the cost too: no separate residual evaluation before the loop
        lin = solver.linearize(state.x, state.lin, state.iteration == 0)
        return lin, 0.5 * jnp.sum(lin.residual ** 2)

    def try_step(state):
        residual = state.lin.residual
        dx, model_drop = solver.step(state.lin, state.radius)
        candidate = state.x + dx
        new_residual = residual_fn(candidate)
        # the actual drop from the residuals' differences (module docstring); non-finite
        # whenever the new cost is, and trust_region_update rejects the step then
        drop = -0.5 * jnp.sum((new_residual - residual) * (new_residual + residual))
        accepted, radius, nu, status = trust_region_update(
            state.radius, state.nu, state.cost, drop, model_drop, dx, state.x, state.iteration,
            tolerances, maxiter=maxiter)
        return state._replace(
            x=jnp.where(accepted, candidate, state.x),
            cost=jnp.where(accepted, 0.5 * jnp.sum(new_residual ** 2), state.cost),
            stale=accepted, radius=radius, nu=nu, iteration=state.iteration + 1, status=status)

    def body(state):
        lin, cost = jax.lax.cond(state.stale, relinearize, lambda s: (s.lin, s.cost), state)
        small = solver.gradient_max(lin) <= tolerances[1]
        state = state._replace(lin=lin, cost=cost, stale=jnp.asarray(False),
                               status=jnp.where((state.status == 0) & small, 2, state.status))
        return jax.lax.cond(state.status == 0, try_step, lambda s: s, state)

    dtype = x0.dtype
    state = _State(x0, jnp.asarray(jnp.inf, dtype), lin0, jnp.asarray(True),
                   jnp.asarray(INITIAL_RADIUS, dtype), jnp.asarray(2.0, dtype), jnp.asarray(0),
                   jnp.asarray(0))
    state = jax.lax.while_loop(lambda s: (s.status == 0) | s.stale, body, state)
    return LoopResult(state.x, state.iteration, state.status, state.lin)


class Linearization(NamedTuple):
    """The Gauss-Newton model of ``0.5 * ||r(x)||^2`` at one x (dense problems)."""

    residual: jax.Array  # (m,) r(x)
    jtj: jax.Array  # (n, n) J^T J
    gradient: jax.Array  # (n,) J^T r


def dense_linearization(residual_fn: Callable[..., jax.Array], x: jax.Array, *args
                        ) -> Linearization:
    """``Linearization`` of ``residual_fn(x, *args)`` with the dense Jacobian of ``jax.jacfwd``."""
    residual = residual_fn(x, *args)
    jac = jax.jacfwd(residual_fn)(x, *args)
    return Linearization(residual, jac.T @ jac, jac.T @ residual)


def dense_cholesky(linearize: Callable[[jax.Array], Linearization]) -> StepSolver:
    """The step solver of dense problems: the damped normal equations by Cholesky.

    linearize: ``x (n,) -> Linearization``. The step is ``-(J^T J + D / radius)^-1 J^T r`` with
    D of the module docstring; the predicted drop ``-(g^T dx + 0.5 dx^T J^T J dx)``.
    """
    def step(lin, radius):
        damping = jnp.clip(jnp.diagonal(lin.jtj), MIN_DIAGONAL, MAX_DIAGONAL) / radius
        factor = jax.scipy.linalg.cho_factor(lin.jtj + jnp.diag(damping))
        dx = -jax.scipy.linalg.cho_solve(factor, lin.gradient)
        return dx, -(jnp.vdot(lin.gradient, dx) + 0.5 * jnp.vdot(dx, lin.jtj @ dx))

    return StepSolver(linearize=lambda x, previous, first: linearize(x), step=step,
                      gradient_max=lambda lin: jnp.max(jnp.abs(lin.gradient)))


def implicit_solve(matvec, b):
    """The linear solve of implicit differentiation, ``A u = b`` with ``A`` the Hessian of the
    cost. Dense LU up to ``IMPLICIT_DENSE_MAX`` unknowns: calibration Hessians mix focal
    lengths (~500 px) with distortion (~1e-2), on which unpreconditioned CG does not converge;
    CG beyond (large bundle problems, then only as accurate as CG gets)."""
    n = b.shape[0]
    if n <= IMPLICIT_DENSE_MAX:
        return jnp.linalg.solve(jax.vmap(matvec)(jnp.eye(n, dtype=b.dtype)).T, b)
    return linear_solve.solve_cg(matvec, b, maxiter=10 * n)


class LMResult(NamedTuple):
    """Result of ``solve``. Scalars are 0-d arrays (vmap gives them a leading axis)."""

    params: jax.Array  # (n,) parameters at the last accepted iterate
    cost: jax.Array  # () 0.5 * sum(residual**2) at params
    residual: jax.Array  # (m,) residual_fn(params, *args)
    iterations: jax.Array  # () int, LM steps tried (accepted or rejected)
    gradient_norm: jax.Array  # () ||J^T r||_2 at params
    converged: jax.Array  # () bool, a tolerance was met within maxiter
    termination: jax.Array  # () int index into TERMINATIONS


def _cost(residual_fn, x, *args):
    return 0.5 * jnp.sum(residual_fn(x, *args) ** 2)


def solve(
    residual_fn: Callable[..., jax.Array],
    x0: jax.Array,
    *args,
    maxiter: int = 100,
    gradient_tolerance: float = 1e-10,
    parameter_tolerance: float = 1e-12,
    function_tolerance: float = 0.0,
) -> LMResult:
    """Minimize ``0.5 * ||residual_fn(x, *args)||^2`` over x: a small dense problem, by
    ``minimize`` with the ``dense_cholesky`` step and the Jacobian of ``jax.jacfwd``.

    residual_fn: pure ``(x (n,), *args) -> (m,)``; every array it needs must come through
      ``args`` (not a closure) for gradients w.r.t. them to be correct.
    x0: (n,) initial parameters (float64 recommended; the dtype is kept).
    args: arrays (or pytrees of arrays) passed positionally to residual_fn.
    maxiter: cap on steps tried (a static int). Tolerances (module docstring; traced: changing
      them does not recompile): defaults tighter than Ceres', for results compared with OpenCV
      to 1e-10 (the function tolerance is off).

    Returns an ``LMResult``; ``converged`` is False at the cap, without progress, or on a
    non-finite cost. Gradients (reverse mode) reach every array of ``args`` by implicit
    differentiation of ``J^T r = 0``.
    """
    tolerances = jnp.asarray([function_tolerance, gradient_tolerance, parameter_tolerance],
                             x0.dtype)

    # the tolerances go through positionally too: custom_root cannot close over a traced array
    def optimality(x, tolerances, *args):
        return jax.grad(_cost, argnums=1)(residual_fn, x, *args)

    @implicit_diff.custom_root(optimality, has_aux=True, solve=implicit_solve)
    def run(init, tolerances, *args):
        def linearize(x):
            return dense_linearization(residual_fn, x, *args)

        lin0 = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype),
                                      jax.eval_shape(linearize, init))
        out = minimize(lambda x: residual_fn(x, *args), dense_cholesky(linearize), init, lin0,
                       tolerances, maxiter=maxiter)
        return out.x, (out.iterations, out.status, out.lin.gradient)

    params, (iterations, status, gradient) = run(jax.lax.stop_gradient(x0), tolerances, *args)
    residual = residual_fn(params, *args)
    cost = 0.5 * jnp.sum(residual**2)
    return LMResult(
        params=params,
        cost=cost,
        residual=residual,
        iterations=iterations,
        # custom_root passes no gradient to its auxiliary outputs: say so rather than give zeros
        gradient_norm=jnp.linalg.norm(jax.lax.stop_gradient(gradient)),
        converged=(status >= 1) & (status <= 3) & jnp.isfinite(cost),
        termination=status,
    )
