"""calibration.lm: the trust-region LM loop with its dense Cholesky step, and the trust-region
rules, against exact fits, finite differences and hand-computed cases."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.calibration import compiler_options, lm


def _exp_residuals(x, t, y):
    return x[0] * jnp.exp(x[1] * t) - y


def test_solve_recovers_an_exact_fit_and_its_gradient():
    with jax.enable_x64(True):
        t = jnp.linspace(0.0, 1.0, 20)
        y = 2.0 * jnp.exp(-1.5 * t)
        out = jax.jit(lambda x0, y: lm.solve(_exp_residuals, x0, t, y))(jnp.array([1.0, 0.0]), y)
        np.testing.assert_allclose(np.asarray(out.params), [2.0, -1.5], rtol=1e-10)
        assert bool(out.converged) and float(out.cost) < 1e-20
        assert lm.TERMINATIONS[int(out.termination)] in ("gradient_tolerance",
                                                          "parameter_tolerance")
        # implicit gradient of the fitted rate w.r.t. the data, against central differences
        def rate(y):
            return lm.solve(_exp_residuals, jnp.array([1.0, 0.0]), t, y).params[1]
        grad = jax.grad(rate)(y)
        e = jnp.zeros_like(y).at[3].set(1e-6)
        numeric = (rate(y + e) - rate(y - e)) / 2e-6
        np.testing.assert_allclose(float(grad[3]), float(numeric), rtol=1e-5)


@pytest.mark.parametrize(
    "cost, new_cost, model_drop, radius, nu, accepted, status",
    [
        (10.0, 9.0, 1.0, 100.0, 2.0, True, 0),  # rho 1: radius x3, nu back to 2
        (10.0, 9.9995, 1.0, 100.0, 4.0, False, 0),  # rho 5e-4 < 1e-3: radius / nu, nu x2
        (10.0, 11.0, 1.0, 100.0, 2.0, False, 0),  # the cost rose
        (10.0, 10.0 - 1e-7, 1e-7, 100.0, 2.0, True, 1),  # |drop| <= 1e-6 * cost
    ])
def test_trust_region_update_follows_ceres(cost, new_cost, model_drop, radius, nu, accepted,
                                           status):
    with jax.enable_x64(True):
        step, x = jnp.array([1.0, 0.0]), jnp.array([5.0, 5.0])
        tolerances = jnp.array([1e-6, 1e-10, 1e-12])
        got = lm.trust_region_update(jnp.asarray(radius), jnp.asarray(nu), jnp.asarray(cost),
                                     jnp.asarray(cost - new_cost), jnp.asarray(model_drop), step, x,
                                     jnp.asarray(0), tolerances, maxiter=50)
        rho = (cost - new_cost) / model_drop
        want_radius = radius / max(1 / 3, 1 - (2 * rho - 1) ** 3) if accepted else radius / nu
        assert bool(got[0]) == accepted
        np.testing.assert_allclose(float(got[1]), want_radius, rtol=1e-12)
        assert float(got[2]) == (2.0 if accepted else 2.0 * nu)
        assert int(got[3]) == status


def test_trust_region_update_stops_at_maxiter_and_on_a_tiny_step():
    with jax.enable_x64(True):
        args = (jnp.asarray(100.0), jnp.asarray(2.0), jnp.asarray(10.0), jnp.asarray(-1.0),
                jnp.asarray(1.0))
        tolerances = jnp.array([1e-6, 1e-10, 1e-12])
        big, x = jnp.array([1.0, 0.0]), jnp.array([5.0, 5.0])
        assert int(lm.trust_region_update(*args, big, x, jnp.asarray(49), tolerances,
                                          maxiter=50)[3]) == 4
        tiny = jnp.array([1e-13, 0.0])
        assert int(lm.trust_region_update(*args, tiny, x, jnp.asarray(0), tolerances,
                                          maxiter=50)[3]) == 3


def test_compiler_options_probe_falls_back_on_an_unknown_option(monkeypatch):
    assert compiler_options.options() == compiler_options.FAST_COMPILE  # this jaxlib knows it
    compiler_options.options.cache_clear()
    monkeypatch.setattr(compiler_options, "FAST_COMPILE", {"xla_cpu_no_such_option": True})
    try:
        assert compiler_options.options() == {}
    finally:
        compiler_options.options.cache_clear()


def test_compiler_options_jit_works_nested_and_at_top_level():
    @compiler_options.jit(static_argnames=("power",))
    def f(x, *, power):
        return x**power

    np.testing.assert_allclose(np.asarray(f(jnp.arange(3.0), power=2)), [0.0, 1.0, 4.0])
    nested = jax.jit(jax.vmap(lambda x: f(x, power=3)))(jnp.arange(3.0))
    np.testing.assert_allclose(np.asarray(nested), [0.0, 1.0, 8.0])
    assert float(jax.grad(lambda x: f(x, power=2))(3.0)) == 6.0


def _offset_residuals(x, offset):
    return jnp.concatenate([x - jnp.array([1.0, 2.0]), offset])


def test_actual_drop_keeps_its_digits_beside_a_large_cost():
    """A residual of 1e8 that no step changes makes the cost 5e15, whose rounding (about 1)
    swallows the late drops (1e-8 and less) when they are taken as ``cost - new_cost``; from the
    residuals' differences they are exact, so the LM reaches the gradient tolerance instead of
    stopping early on a drop of exactly 0."""
    with jax.enable_x64(True):
        out = jax.jit(lambda x0, offset: lm.solve(_offset_residuals, x0, offset))(
            jnp.zeros(2), jnp.array([1e8]))
        assert lm.TERMINATIONS[int(out.termination)] == "gradient_tolerance"
        np.testing.assert_allclose(np.asarray(out.params), [1.0, 2.0], rtol=0, atol=1e-11)
