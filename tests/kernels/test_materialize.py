import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels.materialize import materialize


def _index(x):
    return jnp.floor(jnp.sqrt(x) * 7.0).astype(jnp.int32) % 5


def _consumers(x, table):
    idx = materialize(_index, x)
    return jnp.take(table, idx, axis=0), jnp.zeros((5,)).at[idx.reshape(-1)].add(1.0)


def test_value_equals_plain_call_under_jit_and_vmap():
    x = jnp.asarray(np.random.default_rng(0).uniform(0, 9, (3, 6, 7)), jnp.float32)
    table = jnp.arange(5.0) * 1.5
    plain = jax.vmap(
        lambda v: (
            jnp.take(table, _index(v), axis=0),
            jnp.zeros((5,)).at[_index(v).reshape(-1)].add(1.0),
        )
    )(x)
    got = jax.jit(jax.vmap(lambda v: _consumers(v, table)))(x)
    for a, b in zip(got, plain):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(np.asarray(materialize(_index, x[0])), np.asarray(_index(x[0])))
    nan = x[0].at[0, 0].set(jnp.nan)  # a NaN first element runs fn twice: same value
    np.testing.assert_array_equal(
        np.asarray(jax.jit(materialize, static_argnums=0)(_index, nan)), np.asarray(_index(nan))
    )


def test_compiled_result_is_a_loop_output():
    x = jnp.ones((6, 7), jnp.float32)
    hlo = jax.jit(lambda v: _consumers(v, jnp.arange(5.0))).lower(x).compile().as_text()
    assert re.search(r"\bwhile\(", hlo), (
        "the one-trip loop was folded away: consumers may recompute fn"
    )


def test_needs_an_array():
    with pytest.raises(ValueError, match="array argument"):
        materialize(lambda: jnp.zeros(2))
