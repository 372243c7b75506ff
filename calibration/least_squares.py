"""Least squares for calibration: jaxopt's Levenberg-Marquardt behind one thin wrapper, the
covariance at its optimum, and homogeneous linear least squares.

``solve`` holds ``jaxopt.LevenbergMarquardt`` (the solver of mono and stereo calibration) and
sets every option it uses explicitly: the damped normal equations ``(J^T J + mu I) dx = -J^T r``
(initial ``mu = 1e-6 max diag(J^T J)``), Madsen and Nielsen's stopping rule (``max |J^T r| <=
gradient_tolerance`` or ``||dx|| <= parameter_tolerance * (||x|| - parameter_tolerance)``, as
jaxopt writes it), ``maxiter``, and implicit differentiation with a dense Hessian solve
(``lm.implicit_solve``). The linear solve: for residuals in views (``views``: S shared
parameters, P per view), the Jacobian is not materialized and ``views_normal_solve`` recovers
``J^T J`` from S + P of jaxopt's products ``v -> J^T J v`` and factors it by Cholesky;
otherwise the dense Jacobian of ``jax.jacfwd`` and Cholesky. The arrays go to ``run(x0,
*args)`` positionally: jaxopt's implicit differentiation (``custom_root``, reverse mode only)
reaches the arrays of ``args`` and nothing captured in a closure. The wrapper's contract
(residual function, positional arrays, the views' layout, tolerances in; parameters, cost,
``J^T J``, steps and a convergence flag out) is narrow enough for another LM (optimistix) to
stand behind it.

The decision record "Calibration on jaxopt's Levenberg-Marquardt" keeps the measured options
(``python benchmarks/calibration_vs_opencv.py --options`` prints them).
"""
from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import jaxopt

from jvtrack.calibration import lm

DAMPING = 1e-6  # jaxopt's damping_parameter: the initial mu over max diag(J^T J)


class Solution(NamedTuple):
    """Result of ``solve``. Scalars are 0-d arrays (vmap gives them a leading axis)."""

    params: jax.Array  # (n,) the optimum
    cost: jax.Array  # () 0.5 * sum(residual ** 2) at params
    residual: jax.Array  # (m,) residual_fn(params, *args)
    jtj: jax.Array  # (n, n) J^T J at params (no gradient: constant under jax.grad)
    iterations: jax.Array  # () int, LM steps taken (accepted or rejected)
    converged: jax.Array  # () bool, the stopping rule was met within maxiter, cost finite


def solve(residual_fn: Callable[..., jax.Array], x0: jax.Array, *args,
          views: tuple[int, int] | None = None, maxiter: int = 100,
          gradient_tolerance: float = 1e-10, parameter_tolerance: float = 1e-12) -> Solution:
    """Minimize ``0.5 * ||residual_fn(x, *args)||^2`` by jaxopt's LM (module docstring).

    residual_fn: pure ``(x (n,), *args) -> (m,)``; x0: (n,) start (float64 for calibration);
    args: the arrays residual_fn needs, positionally (gradients reach them); views: None, or
    (S, P) when x is [S shared parameters, then P per view] and each residual depends on the
    shared ones and one view's (``views_normal_solve``); maxiter, tolerances: static Python
    numbers (jaxopt keeps them as solver fields: changing them recompiles).
    """
    structured = views is not None
    # built outside the trace: its __post_init__ makes arrays (the damping caps) that would
    # otherwise be tracers of the enclosing jit, captured by its own jitted update
    with jax.ensure_compile_time_eval():
        solver = jaxopt.LevenbergMarquardt(
            residual_fun=residual_fn, materialize_jac=not structured,
            solver=views_normal_solve(*views) if structured else "cholesky",
            stop_criterion="madsen-nielsen", gtol=gradient_tolerance, xtol=parameter_tolerance,
            tol=0.0, maxiter=maxiter, damping_parameter=DAMPING, geodesic=False,
            implicit_diff=True, implicit_diff_solve=lm.implicit_solve, jit=True, unroll=False)
    params, state = solver.run(x0, *args)
    state = jax.lax.stop_gradient(state)  # custom_root gives its auxiliary outputs no gradient
    # jaxopt's own stopping rule at the last step (its _cond_fun negated)
    met = ((jnp.max(jnp.abs(state.gradient)) <= gradient_tolerance)
           | (jnp.linalg.norm(state.delta)
              <= parameter_tolerance * (jnp.linalg.norm(params) - parameter_tolerance)))
    residual = residual_fn(params, *args)  # outside the solve: it carries gradients
    cost = 0.5 * jnp.sum(residual ** 2)
    if structured:  # J^T J at the optimum, which the matrix-free state does not hold
        at, data = jax.lax.stop_gradient((params, args))
        jacobian_vjp = jax.vjp(lambda x: residual_fn(x, *data), at)[1]

        def normal_product(v):  # J^T (J v)
            return jacobian_vjp(jax.jvp(lambda x: residual_fn(x, *data), (at,), (v,))[1])[0]

        jtj = views_normal_matrix(normal_product, x0.shape[0], *views, dtype=x0.dtype)
    else:
        jtj = state.jtj
    return Solution(params=params, cost=cost, residual=residual, jtj=jtj,
                    iterations=state.iter_num, converged=met & jnp.isfinite(cost))


def views_normal_matrix(matvec: Callable[[jax.Array], jax.Array], n: int, shared_size: int,
                        view_size: int, *, dtype=jnp.float64) -> jax.Array:
    """J^T J (n, n) from S + P of its products, for residuals in V views that share
    ``shared_size`` (S) parameters and each own ``view_size`` (P), unknowns ordered [shared,
    view 0, view 1, ...] (n = S + V P).

    matvec: ``v (n,) -> J^T J v`` on vectors of ``dtype`` (the parameters'). The S unit vectors
    of the shared parameters give the first S columns (``A_ss``, ``A_ps``); for each j < P, the
    sum over the views of view v's j-th unit vector gives, in view v's rows, column j of view
    v's own block ``A_vv`` (the views do not couple each other), so that V P products are not
    needed.
    """
    s, p = shared_size, view_size
    v = (n - s) // p
    if s + v * p != n:
        raise ValueError(f"{n} unknowns are not {s} shared + views of {p}")
    eye = jnp.eye(n, dtype=dtype)
    by_view = eye[s:].reshape(v, p, n).sum(axis=0)  # (P, n): unknown j of every view
    products = jax.vmap(matvec)(jnp.concatenate([eye[:s], by_view]))  # (S + P, n)
    shared = products[:s]  # rows [A_ss | A_sp]
    own = jnp.swapaxes(products[s:, s:].reshape(p, v, p), 0, 1)  # own[v, j, i] = A_vv[i, j]
    a_pp = (jnp.swapaxes(own, 1, 2)[:, :, None, :]
            * jnp.eye(v, dtype=dtype)[:, None, :, None]).reshape(v * p, v * p)
    return jnp.block([[shared[:, :s], shared[:, s:]], [shared[:, s:].T, a_pp]])


def views_normal_solve(shared_size: int, view_size: int) -> Callable[..., jax.Array]:
    """jaxopt's LM linear solver for the layout of ``views_normal_matrix``: jaxopt calls it as
    ``solve(matvec, b, ridge=mu, init=...)`` with ``matvec: v -> J^T J v`` (its
    ``materialize_jac=False`` path); it solves ``(J^T J + mu I) x = b`` by Cholesky of the
    recovered J^T J. Returns the solver (it captures two ints, no array).
    """
    def solve(matvec, b, ridge, init=None):
        del init  # a direct solve: no warm start
        a = views_normal_matrix(matvec, b.shape[0], shared_size, view_size, dtype=b.dtype)
        factor = jax.scipy.linalg.cho_factor(a + ridge * jnp.eye(b.shape[0], dtype=b.dtype))
        return jax.scipy.linalg.cho_solve(factor, b)

    return solve


def covariance(residual: jax.Array, jtj: jax.Array, size: int, *,
               view_size: int | None = None) -> jax.Array:
    """The leading (size, size) block of the covariance ``(J^T J)^-1 * s^2`` at an optimum.

    residual: (m,) the residuals at the optimum; jtj: (n, n) J^T J there (``Solution.jtj``);
    size: how many leading parameters to return the covariance of; view_size: None, or P when
    the parameters after the first ``size`` are views of P each that only the leading ones
    couple (the layout of ``views_normal_matrix``): they are eliminated by the Schur complement,
    ``cov = (A_ss - A_sp A_pp^-1 A_ps)^-1 s^2`` with A_pp block-diagonal, instead of inverting
    J^T J whole (XLA:CPU solves many right-hand sides at once slowly). ``s^2 = sum(r^2) / (m -
    n)`` is the residual variance (m residuals, n parameters), so the result is in squared
    parameter units. A rank-deficient J (gauge freedom, degenerate views) gives inf/nan entries
    rather than an exception.
    """
    m, n = residual.shape[0], jtj.shape[0]
    variance = jnp.sum(residual**2) / max(m - n, 1)
    if view_size is None:
        return jnp.linalg.inv(jtj)[:size, :size] * variance
    a_ss = jtj[:size, :size]
    v = (n - size) // view_size
    a_sp = jtj[:size, size:].reshape(size, v, view_size)
    a_pp = jnp.einsum("aiaj->aij", jtj[size:, size:].reshape(v, view_size, v, view_size))
    reduced = a_ss - jnp.einsum("ivp,vpq,jvq->ij", a_sp, jnp.linalg.inv(a_pp), a_sp)
    return jnp.linalg.inv(reduced) * variance


def null_vector(a: jax.Array) -> jax.Array:
    """Homogeneous linear least squares: the unit x (n,) minimizing ||a x|| for a (m, n).

    The last right singular vector (via SVD; rows are zero-padded to n when m < n, so an
    exactly determined system still gives its null vector). Sign arbitrary.
    """
    m, n = a.shape
    if m < n:
        a = jnp.concatenate([a, jnp.zeros((n - m, n), a.dtype)], axis=0)
    return jnp.linalg.svd(a, full_matrices=False)[2][-1]
