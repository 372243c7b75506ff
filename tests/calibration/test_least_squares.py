"""calibration.least_squares: the jaxopt LM wrapper (exact fits, implicit gradients against
finite differences, the convergence flag, on plain residuals and on residuals by views, with
the views' own cost gradient), the block Jacobian and the cost gradient of residuals by views
against plain autodiff, and the Schur-complement covariance against numpy."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.calibration import least_squares

pytestmark = pytest.mark.usefixtures("float64")


def _exp_residuals(x, t, y):
    return x[0] * jnp.exp(x[1] * t) - y


def _views_residuals(x, t, y):
    """View v (of V): a exp(b_v t) + c_v - y_v; x = [a, b_0, c_0, b_1, c_1, ...]."""
    b, c = x[1::2], x[2::2]
    return (x[0] * jnp.exp(b[:, None] * t) + c[:, None] - y).ravel()


def _one_view(shared, own, t, y):
    return shared[0] * jnp.exp(own[0] * t) + own[1] - y


_blocks = least_squares.view_blocks(_one_view, 1, 2, data_axes=(None, 0))


def _blocks_residuals(x, t, y):
    """_views_residuals through view_blocks (the block Jacobian as its JVP)."""
    return _blocks(x, t, y).ravel()


_gradient = least_squares.view_gradient(_one_view, 1, 2, data_axes=(None, 0))


@pytest.mark.parametrize("residual_fn, gradient_fn", [
    (_views_residuals, None), (_blocks_residuals, None), (_blocks_residuals, _gradient)],
    ids=["plain", "view-blocks", "view-blocks-and-gradient"])
def test_solve_recovers_an_exact_fit_and_its_gradient(residual_fn, gradient_fn):
    t = jnp.linspace(0.0, 1.0, 20)
    truth = jnp.array([2.0, -1.5, 0.3, -0.5, -0.2, 0.7, 0.1])
    y = _views_residuals(truth, t, 0.0).reshape(3, -1)
    start = jnp.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])

    def fit(y):
        return least_squares.solve(residual_fn, start, t, y, maxiter=100, gradient_fn=gradient_fn)

    out = jax.jit(fit)(y)
    np.testing.assert_allclose(np.asarray(out.params), truth, rtol=1e-9, atol=1e-10)
    assert bool(out.converged) and float(out.cost) < 1e-20 and 1 < int(out.iterations) < 100
    jac = np.asarray(jax.jacfwd(_views_residuals)(out.params, t, y))
    np.testing.assert_allclose(np.asarray(out.jtj), jac.T @ jac, rtol=1e-9, atol=1e-12)
    # implicit gradient of a fitted rate w.r.t. the data, against central differences, by
    # jax.grad of a jitted solve (the solver is built outside the trace of the jit)
    def rate(y):
        return fit(y).params[3]
    grad = jax.grad(jax.jit(rate))(y)
    e = jnp.zeros_like(y).at[1, 3].set(1e-6)
    numeric = (rate(y + e) - rate(y - e)) / 2e-6
    np.testing.assert_allclose(float(grad[1, 3]), float(numeric), rtol=1e-5)
    assert abs(float(grad[1, 3])) > 1e-3


def test_solve_says_not_converged_at_the_step_cap():
    t = jnp.linspace(0.0, 1.0, 20)
    y = 2.0 * jnp.exp(-1.5 * t)
    out = least_squares.solve(_exp_residuals, jnp.array([1.0, 0.0]), t, y, maxiter=2)
    assert int(out.iterations) == 2 and not bool(out.converged)


def _views_problem(seed):
    rng = np.random.default_rng(seed)
    v, k, s, p = 4, 7, 3, 2
    return (jnp.asarray(rng.normal(size=(v, k))), jnp.asarray(rng.normal(size=(v, k, s))),
            jnp.asarray(rng.normal(size=(v, k, p))))


def _dense_jacobian(j_shared, j_views):
    """The (V k, S + V P) Jacobian of the blocks, by a loop."""
    v, k, s = j_shared.shape
    p = j_views.shape[-1]
    jac = np.zeros((v * k, s + v * p))
    for i in range(v):
        jac[i * k:(i + 1) * k, :s] = j_shared[i]
        jac[i * k:(i + 1) * k, s + i * p:s + (i + 1) * p] = j_views[i]
    return jac


def test_view_blocks_derivatives_are_plain_autodiff():
    rng = np.random.default_rng(2)
    t = jnp.linspace(0.0, 1.0, 5)
    x = jnp.asarray(rng.normal(size=7))
    y = jnp.asarray(rng.normal(size=(3, 5)))
    np.testing.assert_allclose(np.asarray(_blocks_residuals(x, t, y)),
                               np.asarray(_views_residuals(x, t, y)), rtol=1e-15)
    # the Jacobian in the unknowns (the block rule) and in the data (jax.jvp of the residuals)
    for argnum in (0, 2):
        np.testing.assert_allclose(
            np.asarray(jax.jacfwd(_blocks_residuals, argnum)(x, t, y)),
            np.asarray(jax.jacfwd(_views_residuals, argnum)(x, t, y)), rtol=1e-12, atol=1e-15)
    # reverse mode transposes the rule: the gradient of a cost in x and in the data
    def cost(fn):
        return lambda x, y: jnp.sum(jnp.sin(fn(x, t, y)) * jnp.arange(15.0))
    for argnum in (0, 1):
        np.testing.assert_allclose(
            np.asarray(jax.grad(cost(_blocks_residuals), argnum)(x, y)),
            np.asarray(jax.grad(cost(_views_residuals), argnum)(x, y)), rtol=1e-12, atol=1e-15)


def test_view_gradient_is_the_cost_gradient():
    """view_gradient sums the shared part over the views: jax.grad of the whole cost, in the
    unknowns and (differentiated once more, as implicit differentiation does) in the data."""
    rng = np.random.default_rng(3)
    t = jnp.linspace(0.0, 1.0, 5)
    x = jnp.asarray(rng.normal(size=7))
    y = jnp.asarray(rng.normal(size=(3, 5)))

    def cost_gradient(x, t, y):
        return jax.grad(lambda x: 0.5 * jnp.sum(_views_residuals(x, t, y) ** 2))(x)

    np.testing.assert_allclose(np.asarray(_gradient(x, t, y)),
                               np.asarray(cost_gradient(x, t, y)), rtol=1e-12)
    for argnum in (0, 2):
        np.testing.assert_allclose(np.asarray(jax.jacfwd(_gradient, argnum)(x, t, y)),
                                   np.asarray(jax.jacfwd(cost_gradient, argnum)(x, t, y)),
                                   rtol=1e-11, atol=1e-13)


def test_covariance_by_schur_complement_is_the_inverse_block():
    r, js, jp = _views_problem(1)
    jac = _dense_jacobian(np.asarray(js), np.asarray(jp))
    m, n = jac.shape
    residual = np.asarray(r).ravel()
    expected = np.linalg.inv(jac.T @ jac)[:3, :3] * np.sum(residual ** 2) / (m - n)
    jtj = jnp.asarray(jac.T @ jac)
    np.testing.assert_allclose(
        np.asarray(least_squares.covariance(jnp.asarray(residual), jtj, 3, view_size=2)),
        expected, rtol=1e-10)
    np.testing.assert_allclose(
        np.asarray(least_squares.covariance(jnp.asarray(residual), jtj, 3)), expected,
        rtol=1e-10)


def test_null_vector_against_numpy_svd():
    a = np.random.default_rng(2).normal(size=(8, 5))
    x = np.asarray(least_squares.null_vector(jnp.asarray(a)))
    want = np.linalg.svd(a)[2][-1]
    np.testing.assert_allclose(np.abs(x), np.abs(want), atol=1e-12)
    # fewer rows than unknowns: a null vector of the system
    x = np.asarray(least_squares.null_vector(jnp.asarray(a[:3])))
    np.testing.assert_allclose(a[:3] @ x, 0.0, atol=1e-12)
    assert np.linalg.norm(x) == pytest.approx(1.0)
