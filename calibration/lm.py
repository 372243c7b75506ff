"""The one wrapper around jaxopt's Levenberg-Marquardt solver.

Everything in ``jvtrack.calibration`` that solves a nonlinear least-squares problem goes through
``solve``. It fixes every jaxopt option explicitly (jaxopt's defaults are a CG solve, no
materialized Jacobian, 30 iterations, tol 1e-3), passes the problem's arrays positionally to
``run(x0, *args)`` so that implicit differentiation reaches them (keyword arguments and arrays
captured in closures break it: jaxopt differentiates only ``run``'s positional arguments;
tests/test_calibration_mono.py differentiates through it), and reports failure as data
(``converged``) instead of raising. Gradients through ``solve`` are reverse-mode only
(``jax.grad``/``jax.vjp``; ``jax.jvp`` fails), with respect to ``x0``-independent ``args``: the
optimum is differentiated implicitly through the optimality condition ``J^T r = 0``.

Keep it narrow: a residual function, a flat parameter vector, positional arrays, a NamedTuple
out, so that another LM (optimistix) could replace it without touching its callers.

Call it inside ``jax.jit`` (the calibration entry points do): jaxopt builds a new solver object,
and so a new inner jit, for every eager call.
"""

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import jaxopt
from jaxopt import linear_solve


class LMResult(NamedTuple):
    """Result of ``solve``. Scalars are 0-d arrays (vmap gives them a leading axis)."""

    params: jax.Array  # (n,) parameters at the last accepted iterate
    cost: jax.Array  # () 0.5 * sum(residual**2) at params
    residual: jax.Array  # (m,) residual_fn(params, *args)
    iterations: jax.Array  # () int, LM iterations run
    gradient_norm: jax.Array  # () ||J^T r||_2 at params
    converged: jax.Array  # () bool, the stopping criterion was met within maxiter


_IMPLICIT_SOLVES = {
    "lu": linear_solve.solve_lu,
    "cholesky": linear_solve.solve_cholesky,
    "cg": linear_solve.solve_cg,
    "normal_cg": linear_solve.solve_normal_cg,
}


@dataclasses.dataclass(eq=False)
class _LMWithDiag(jaxopt.LevenbergMarquardt):
    """jaxopt's LM with a caller-supplied diag(J^T J) for the initial damping (see ``solve``)."""

    jtj_diag: Callable | None = None

    def _jtj_diag_op(self, params, *args, **kwargs):
        return self.jtj_diag(lambda v: self._jtj_op(params, v, *args, **kwargs))


def solve(
    residual_fn: Callable[..., jax.Array],
    x0: jax.Array,
    *args,
    maxiter: int = 100,
    tol: float = 1e-8,
    solver: str | Callable = "cholesky",
    materialize_jac: bool = True,
    damping: float = 1e-6,
    stop_criterion: str = "grad-l2-norm",
    xtol: float = 1e-12,
    gtol: float = 1e-10,
    implicit_solve: str | Callable = "lu",
    jtj_diag: Callable | None = None,
) -> LMResult:
    """Minimize ``0.5 * ||residual_fn(x, *args)||^2`` over x by Levenberg-Marquardt.

    residual_fn: pure ``(x (n,), *args) -> (m,)``; every array it needs must come through
      ``args`` (not a closure) for gradients w.r.t. them to be correct.
    x0: (n,) initial parameters (float64 recommended; the dtype is kept).
    args: arrays (or pytrees of arrays) passed positionally to residual_fn.
    maxiter: iteration cap (a static int).
    tol: with ``stop_criterion="grad-l2-norm"``, stop when ``||J^T r||_2 <= tol``.
    solver: linear solve of the damped normal equations: ``"cholesky"``, ``"lu"``, ``"inv"``,
      ``"qr"`` (these need ``materialize_jac=True``), or a callable
      ``solver(matvec, b, ridge=..., init=...) -> x`` solving ``(J^T J + ridge I) x = b``
      where ``matvec(v) = J^T J v`` (use with ``materialize_jac=False``).
    materialize_jac: build the dense (m, n) Jacobian by forward mode (small problems) or
      work matrix-free with J^T J products (large problems, callable solver).
    damping: initial damping relative to ``max(diag(J^T J))``.
    stop_criterion: ``"grad-l2-norm"`` (uses tol) or ``"madsen-nielsen"`` (stop when
      ``||g||_inf <= gtol`` or the step is below ``xtol * (||x|| - xtol)``).
    implicit_solve: linear solver for implicit differentiation of the optimum: ``"lu"``
      (dense, small problems), ``"cholesky"``, ``"cg"``, ``"normal_cg"`` or a callable
      ``(matvec, b) -> x``.
    jtj_diag: None, or a static callable ``jtj_diag(matvec) -> (n,)`` giving diag(J^T J) from
      ``matvec(v) = J^T J v``, for the initial damping with ``materialize_jac=False``. Without
      it jaxopt computes that diagonal as ``vmap(matvec)(eye(n))`` (n products, an (n, n)
      identity), which large structured problems (bundle adjustment) cannot afford.

    Returns an ``LMResult``. ``converged`` is False when maxiter ran out first; the other
    fields then hold the last iterate. A non-finite cost or gradient also gives False.
    """
    implicit = _IMPLICIT_SOLVES.get(implicit_solve, implicit_solve)
    # Built under ensure_compile_time_eval: jaxopt's __post_init__ creates arrays
    # (damping_factor_max, ...) and jits a bound method; built inside a jit trace those arrays
    # would be tracers leaked into the inner jit, and jax.grad(jax.jit(f)) then fails with
    # "No constant handler for type DynamicJaxprTracer".
    with jax.ensure_compile_time_eval():
        extra = {} if jtj_diag is None else {"jtj_diag": jtj_diag}
        lm = (jaxopt.LevenbergMarquardt if jtj_diag is None else _LMWithDiag)(
            residual_fun=residual_fn,
            maxiter=maxiter,
            tol=tol,
            xtol=xtol,
            gtol=gtol,
            stop_criterion=stop_criterion,
            solver=solver,
            materialize_jac=materialize_jac,
            damping_parameter=damping,
            geodesic=False,
            implicit_diff=True,
            implicit_diff_solve=implicit,
            jit=True,
            **extra,
        )
    params, state = lm.run(x0, *args)
    cost, residual, iterations, error = state.value, state.residual, state.iter_num, state.error
    if stop_criterion == "grad-l2-norm":
        met = error <= tol
    else:
        step_small = jnp.linalg.norm(state.delta) <= xtol * (jnp.linalg.norm(params) - xtol)
        met = (jnp.max(jnp.abs(state.gradient)) <= gtol) | step_small
    return LMResult(
        params=params,
        cost=cost,
        residual=residual,
        iterations=iterations,
        gradient_norm=error,
        converged=(met | (iterations < maxiter)) & jnp.isfinite(cost) & jnp.isfinite(error),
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


def covariance(residual_fn: Callable[..., jax.Array], params: jax.Array, *args) -> jax.Array:
    """Covariance of least-squares estimates at an optimum: ``(J^T J)^-1 * s^2``.

    residual_fn, args: as given to ``solve``; params: (n,) the optimum.
    ``s^2 = sum(r^2) / (m - n)`` is the residual variance (m residuals, n parameters), so the
    result is in squared parameter units, (n, n). The Jacobian is dense (forward mode): for
    calibration-sized problems only. A rank-deficient J (gauge freedom, degenerate views)
    gives inf/nan entries rather than an exception.
    """
    residual = residual_fn(params, *args)
    jac = jax.jacfwd(residual_fn)(params, *args)
    m, n = jac.shape
    variance = jnp.sum(residual**2) / max(m - n, 1)
    return jnp.linalg.inv(jac.T @ jac) * variance
