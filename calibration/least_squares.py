"""Least squares for calibration: jaxopt's Levenberg-Marquardt behind one thin wrapper, the
covariance at its optimum, and homogeneous linear least squares.

``solve`` holds ``jaxopt.LevenbergMarquardt`` (the solver of mono and stereo calibration) and
sets every option it uses explicitly: a materialized Jacobian (the caller's ``jacobian``, or
``jax.jacfwd``), the damped normal equations ``(J^T J + mu I) dx = -J^T r`` solved by Cholesky,
Madsen and Nielsen's stopping rule (``max |J^T r| <= gradient_tolerance`` or ``||dx|| <=
parameter_tolerance * (||x|| - parameter_tolerance)``, as jaxopt writes it), ``maxiter``, the
initial damping ``mu = 1e-6 max diag(J^T J)`` and implicit differentiation with a dense
Hessian solve (``lm.implicit_solve``). The arrays go to ``run(x0, *args)`` positionally:
jaxopt's implicit differentiation (``custom_root``, reverse mode only) reaches the arrays of
``args`` and nothing captured in a closure. The wrapper's contract (residual function,
positional arrays, a Jacobian, tolerances in; parameters, cost, ``J^T J``, steps and a
convergence flag out) is narrow enough for another LM (optimistix) to stand behind it.

The decision record "Calibration on jaxopt's Levenberg-Marquardt" keeps the measured options.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import jaxopt

from jvtrack.calibration import lm

DAMPING = 1e-6  # jaxopt's damping_parameter: the initial mu over max diag(J^T J)


class _LevenbergMarquardt(jaxopt.LevenbergMarquardt):
    """jaxopt 0.8.5's LM with its documented ``jac_fun`` used when ``materialize_jac`` is on
    (its ``__post_init__`` installs ``jax.jacfwd`` when no ``jac_fun`` is given, and otherwise
    nothing, so that a given ``jac_fun`` fails with AttributeError)."""

    def __post_init__(self):
        super().__post_init__()
        if self.materialize_jac and self.jac_fun is not None:
            self._jac_fun = self.jac_fun


class Solution(NamedTuple):
    """Result of ``solve``. Scalars are 0-d arrays (vmap gives them a leading axis)."""

    params: jax.Array  # (n,) the optimum
    cost: jax.Array  # () 0.5 * sum(residual ** 2) at params
    residual: jax.Array  # (m,) residual_fn(params, *args)
    jtj: jax.Array  # (n, n) J^T J at params (no gradient: constant under jax.grad)
    iterations: jax.Array  # () int, LM steps taken (accepted or rejected)
    converged: jax.Array  # () bool, the stopping rule was met within maxiter, cost finite


def solve(residual_fn: Callable[..., jax.Array], x0: jax.Array, *args,
          jacobian: Callable[..., jax.Array] | None = None, maxiter: int = 100,
          gradient_tolerance: float = 1e-10, parameter_tolerance: float = 1e-12) -> Solution:
    """Minimize ``0.5 * ||residual_fn(x, *args)||^2`` by jaxopt's LM (module docstring).

    residual_fn: pure ``(x (n,), *args) -> (m,)``; x0: (n,) start (float64 for calibration);
    args: the arrays residual_fn needs, positionally (gradients reach them); jacobian: None
    (``jax.jacfwd``) or ``(x, *args) -> (m, n)`` the dense Jacobian of residual_fn, e.g. from
    per-view blocks (``views_jacobian``); maxiter, tolerances: static Python numbers (jaxopt
    keeps them as solver fields: changing them recompiles).
    """
    # built outside the trace: its __post_init__ makes arrays (the damping caps) that would
    # otherwise be tracers of the enclosing jit, captured by its own jitted update
    with jax.ensure_compile_time_eval():
        solver = _LevenbergMarquardt(
            residual_fun=residual_fn, jac_fun=jacobian, materialize_jac=True,
            solver="cholesky", stop_criterion="madsen-nielsen", gtol=gradient_tolerance,
            xtol=parameter_tolerance, tol=0.0, maxiter=maxiter, damping_parameter=DAMPING,
            geodesic=False, implicit_diff=True, implicit_diff_solve=lm.implicit_solve, jit=True,
            unroll=False)
    params, state = solver.run(x0, *args)
    state = jax.lax.stop_gradient(state)  # custom_root gives its auxiliary outputs no gradient
    # jaxopt's own stopping rule at the last step (its _cond_fun negated)
    met = ((jnp.max(jnp.abs(state.gradient)) <= gradient_tolerance)
           | (jnp.linalg.norm(state.delta)
              <= parameter_tolerance * (jnp.linalg.norm(params) - parameter_tolerance)))
    residual = residual_fn(params, *args)  # outside the solve: it carries gradients
    cost = 0.5 * jnp.sum(residual ** 2)
    return Solution(params=params, cost=cost, residual=residual, jtj=state.jtj,
                    iterations=state.iter_num, converged=met & jnp.isfinite(cost))


def views_normal_solve(shared_size: int, view_size: int) -> Callable[..., jax.Array]:
    """A linear solver for jaxopt's LM with a matrix-free Jacobian (``materialize_jac=False``),
    for residuals in V blocks that share ``shared_size`` (S) parameters and each own
    ``view_size`` (P), unknowns ordered [shared, view 0, view 1, ...] (``views_jacobian``).

    jaxopt calls it as ``solve(matvec, b, ridge=mu, init=...)`` with ``matvec: v -> J^T J v``.
    J^T J is recovered exactly from S + P products, not n: the S unit vectors of the shared
    parameters give its first S columns (``A_ss``, ``A_ps``), and for each j < P the sum over
    the views of view v's j-th unit vector gives, in view v's rows, column j of view v's own
    block ``A_vv`` (the views do not couple each other). Then ``(J^T J + mu I) x = b`` by
    Cholesky. Returns the solver (a static function: it captures two ints, no array).
    """
    def solve(matvec, b, ridge, init=None):
        del init  # a direct solve: no warm start
        n, s, p = b.shape[0], shared_size, view_size
        v = (n - s) // p
        eye = jnp.eye(n, dtype=b.dtype)
        by_view = eye[s:].reshape(v, p, n).sum(axis=0)  # (P, n): column j of every view
        products = jax.vmap(matvec)(jnp.concatenate([eye[:s], by_view]))  # (S + P, n)
        shared = products[:s]  # rows of J^T J: [A_ss | A_sp]
        own = jnp.swapaxes(products[s:, s:].reshape(p, v, p), 0, 1)  # (V, j, i) = A_vv[i, j]
        a_pp = (jnp.swapaxes(own, 1, 2)[:, :, None, :]
                * jnp.eye(v, dtype=b.dtype)[:, None, :, None]).reshape(v * p, v * p)
        a = jnp.block([[shared[:, :s], shared[:, s:]], [shared[:, s:].T, a_pp]])
        factor = jax.scipy.linalg.cho_factor(a + ridge * eye)
        return jax.scipy.linalg.cho_solve(factor, b)

    return solve


def views_jacobian(j_shared: jax.Array, j_views: jax.Array) -> jax.Array:
    """The dense Jacobian of V residual blocks that share S parameters and each own P.

    j_shared: (V, k, S) view v's k residuals in the shared parameters; j_views: (V, k, P) in
    view v's own. Returns (V k, S + V P), the unknowns ordered [shared, view 0, view 1, ...]
    and the residuals by view; the zeros off the block diagonal are written, not computed
    (``jax.jacfwd`` would push all S + V P tangents through every view).
    """
    v, k, s = j_shared.shape
    p = j_views.shape[-1]
    own = j_views[:, :, None, :] * jnp.eye(v, dtype=j_views.dtype)[:, None, :, None]
    return jnp.concatenate([j_shared.reshape(v * k, s), own.reshape(v * k, v * p)], axis=1)


def covariance(residual: jax.Array, jtj: jax.Array, size: int, *,
               view_size: int | None = None) -> jax.Array:
    """The leading (size, size) block of the covariance ``(J^T J)^-1 * s^2`` at an optimum.

    residual: (m,) the residuals at the optimum; jtj: (n, n) J^T J there (``Solution.jtj``);
    size: how many leading parameters to return the covariance of; view_size: None, or P when
    the parameters after the first ``size`` are views of P each that only the leading ones
    couple (the layout of ``views_jacobian``): they are eliminated by the Schur complement,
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
