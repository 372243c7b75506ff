"""Least squares for calibration: jaxopt's Levenberg-Marquardt behind one thin wrapper, residuals
by views whose Jacobian is built from per-view blocks, the covariance at an optimum, and
homogeneous linear least squares.

``solve`` holds ``jaxopt.LevenbergMarquardt`` (the solver of mono and stereo calibration) and
sets every option it uses explicitly: a materialized Jacobian (``materialize_jac=True``,
jaxopt's ``jax.jacfwd``) and the damped normal equations ``(J^T J + mu I) dx = -J^T r`` solved
by Cholesky (initial ``mu = 1e-6 max diag(J^T J)``), Madsen and Nielsen's stopping rule (``max
|J^T r| <= gradient_tolerance`` or ``||dx|| <= parameter_tolerance * (||x|| -
parameter_tolerance)``, as jaxopt writes it), ``maxiter``. Gradients come by implicit
differentiation (jaxopt's ``custom_root``, reverse mode only) of the optimality condition ``grad
cost(x*) = 0`` with a dense Hessian solve (``lm.implicit_solve``). Residuals in views (S shared
parameters, P per view, each residual depending on the shared ones and one view's) go through
:func:`view_blocks`, whose JVP is the per-view block Jacobian: ``jax.jacfwd`` then
differentiates each view in its S + P unknowns instead of pushing all S + V P tangents through
every residual. Their cost's gradient, :func:`view_gradient`, given as the optimality condition,
is differentiated once more view by view in S + P unknowns, where jaxopt's own (``J^T r`` by
reverse mode) would be differentiated through the block JVP's rule. The arrays go to ``run(x0,
*args)`` positionally: implicit differentiation reaches the arrays of ``args`` and nothing
captured in a closure. The wrapper's contract (residual function, positional arrays, tolerances
in; parameters, cost, ``J^T J``, steps and a convergence flag out) is narrow enough for another
LM (optimistix) to stand behind it.

The decision record "Calibration on jaxopt's Levenberg-Marquardt" keeps the measured options
(``python benchmarks/calibration_vs_opencv.py --options`` prints them): the materialized
block Jacobian compiles in about half the time of jaxopt's matrix-free products and solves as
fast.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import jaxopt
from jax.custom_derivatives import SymbolicZero
from jaxopt import implicit_diff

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


def solve(residual_fn: Callable[..., jax.Array], x0: jax.Array, *args, maxiter: int = 100,
          gradient_tolerance: float = 1e-10, parameter_tolerance: float = 1e-12,
          gradient_fn: Callable[..., jax.Array] | None = None) -> Solution:
    """Minimize ``0.5 * ||residual_fn(x, *args)||^2`` by jaxopt's LM (module docstring).

    residual_fn: pure ``(x (n,), *args) -> (m,)`` (for residuals in views, built on
    :func:`view_blocks`); x0: (n,) start (float64 for calibration); args: the arrays
    residual_fn needs, positionally (gradients reach them); maxiter, tolerances: static Python
    numbers (jaxopt keeps them as solver fields: changing them recompiles); gradient_fn: the
    cost's gradient ``(x, *args) -> (n,)``, the optimality condition that implicit
    differentiation differentiates (for residuals in views, :func:`view_gradient`'s), or None
    for jaxopt's own (``J^T r`` by reverse mode through residual_fn).
    """
    # built outside the trace: its __post_init__ makes arrays (the damping caps) that would
    # otherwise be tracers of the enclosing jit, captured by its own jitted update
    with jax.ensure_compile_time_eval():
        solver = jaxopt.LevenbergMarquardt(
            residual_fun=residual_fn, materialize_jac=True, solver="cholesky",
            stop_criterion="madsen-nielsen", gtol=gradient_tolerance, xtol=parameter_tolerance,
            tol=0.0, maxiter=maxiter, damping_parameter=DAMPING, geodesic=False,
            implicit_diff=gradient_fn is None, implicit_diff_solve=lm.implicit_solve, jit=True,
            unroll=False)
    run = solver.run
    if gradient_fn is not None:
        run = implicit_diff.custom_root(gradient_fn, has_aux=True, solve=lm.implicit_solve)(run)
    params, state = run(x0, *args)
    state = jax.lax.stop_gradient(state)  # custom_root gives its auxiliary outputs no gradient
    # jaxopt's own stopping rule at the last step (its _cond_fun negated)
    met = ((jnp.max(jnp.abs(state.gradient)) <= gradient_tolerance)
           | (jnp.linalg.norm(state.delta)
              <= parameter_tolerance * (jnp.linalg.norm(params) - parameter_tolerance)))
    residual = residual_fn(params, *args)  # outside the solve: it carries gradients
    cost = 0.5 * jnp.sum(residual ** 2)
    return Solution(params=params, cost=cost, residual=residual, jtj=state.jtj,
                    iterations=state.iter_num, converged=met & jnp.isfinite(cost))


def view_blocks(view_residuals: Callable[..., jax.Array], shared_size: int, view_size: int,
                data_axes: tuple[int | None, ...]) -> Callable[..., jax.Array]:
    """Residuals by views whose derivative is built from the per-view block Jacobians.

    view_residuals: pure ``(shared (S,), own (P,), *view_data) -> (M,)``, one view's residuals;
    data_axes: the vmap axis of each data array over the views (None: shared by all views).
    Returns ``blocks(x (S + V P,), *data) -> (V, M)``, x ordered [shared, view 0, view 1, ...].
    Its values are those of vmapping ``view_residuals``; its JVP (``jax.custom_jvp``) is each
    view's Jacobian in its S + P unknowns (``jax.jacfwd``, S + P tangents, computed once from
    the primals) contracted with the tangent, so ``jax.jacfwd`` of ``blocks`` (S + V P
    tangents) contracts the blocks instead of differentiating every residual in every unknown.
    A tangent of the data (gradients with respect to the observations) goes through
    ``jax.jvp`` of the residuals; reverse mode (implicit differentiation) transposes the rule.
    """
    in_axes = (None, 0, *data_axes)
    batched = jax.vmap(view_residuals, in_axes)
    jacobians = jax.vmap(jax.jacfwd(view_residuals, argnums=(0, 1)), in_axes)

    @jax.custom_jvp
    def split_blocks(shared, own, *data):
        return batched(shared, own, *data)

    def jvp(primals, tangents):
        shared, own, *data = primals
        d_shared, d_own, *d_data = tangents
        out = split_blocks(shared, own, *data)
        tangent = jnp.zeros_like(out)
        if not (isinstance(d_shared, SymbolicZero) and isinstance(d_own, SymbolicZero)):
            j_shared, j_own = jacobians(shared, own, *data)  # (V, M, S), (V, M, P)
            if not isinstance(d_shared, SymbolicZero):
                tangent = tangent + jnp.einsum("vms,s->vm", j_shared, d_shared)
            if not isinstance(d_own, SymbolicZero):
                tangent = tangent + jnp.einsum("vmp,vp->vm", j_own, d_own)
        if not all(isinstance(d, SymbolicZero) for d in d_data):
            d_data = [jnp.zeros(d.shape, d.dtype) if isinstance(d, SymbolicZero) else d
                      for d in d_data]
            tangent = tangent + jax.jvp(lambda *values: batched(shared, own, *values),
                                        tuple(data), tuple(d_data))[1]
        return out, tangent

    split_blocks.defjvp(jvp, symbolic_zeros=True)

    def blocks(x, *data):
        own = x[shared_size:].reshape(-1, view_size)
        return split_blocks(x[:shared_size], own, *data)

    return blocks


def view_gradient(view_residuals: Callable[..., jax.Array], shared_size: int, view_size: int,
                  data_axes: tuple[int | None, ...]) -> Callable[..., jax.Array]:
    """The gradient of ``0.5 * sum(r ** 2)`` over the residuals of :func:`view_blocks` (same
    arguments), view by view: ``gradient(x (S + V P,), *data) -> (S + V P,)``, the shared
    part summed over the views. As ``solve``'s ``gradient_fn``, implicit differentiation
    differentiates each view's cost in its S + P unknowns."""
    def view_cost(shared, own, *data):
        return 0.5 * jnp.sum(view_residuals(shared, own, *data) ** 2)

    per_view = jax.vmap(jax.grad(view_cost, argnums=(0, 1)), (None, 0, *data_axes))

    def gradient(x, *data):
        d_shared, d_own = per_view(x[:shared_size], x[shared_size:].reshape(-1, view_size),
                                   *data)  # (V, S), (V, P)
        return jnp.concatenate([d_shared.sum(axis=0), d_own.ravel()])

    return gradient


def covariance(residual: jax.Array, jtj: jax.Array, size: int, *,
               view_size: int | None = None) -> jax.Array:
    """The leading (size, size) block of the covariance ``(J^T J)^-1 * s^2`` at an optimum.

    residual: (m,) the residuals at the optimum; jtj: (n, n) J^T J there (``Solution.jtj``);
    size: how many leading parameters to return the covariance of; view_size: None, or P when
    the parameters after the first ``size`` are views of P each that only the leading ones
    couple (the layout of :func:`view_blocks`): they are eliminated by the Schur complement,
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
