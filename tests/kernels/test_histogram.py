import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import histogram


def test_weighted_histogram_matches_bincount():
    rng = np.random.default_rng(0)
    idx = rng.integers(0, 720, (30, 40))
    w = rng.random((30, 40)).astype(np.float32)
    ref = np.bincount(idx.ravel(), w.ravel(), minlength=720)
    got = np.asarray(histogram.weighted_histogram(idx, w, num_bins=720))
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-5)
    jitted = jax.jit(histogram.weighted_histogram, static_argnames="num_bins")
    np.testing.assert_allclose(np.asarray(jitted(idx, w, num_bins=720)), got, rtol=1e-6)


def test_weighted_histogram_channels():
    rng = np.random.default_rng(2)
    idx = rng.integers(0, 30, (7, 9))
    w = rng.random((7, 9, 3)).astype(np.float32)
    got = np.asarray(histogram.weighted_histogram(idx, w, num_bins=30))
    ref = np.stack(
        [np.bincount(idx.ravel(), w[..., c].ravel(), minlength=30) for c in range(3)], -1
    )
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-6)


def test_weighted_histogram_vmap_equals_loop():
    rng = np.random.default_rng(1)
    idx = rng.integers(0, 10, (3, 50))
    w = rng.standard_normal((3, 50)).astype(np.float32)
    f = lambda i, v: histogram.weighted_histogram(i, v, num_bins=10)
    loop = np.stack([np.asarray(f(i, v)) for i, v in zip(idx, w)])
    np.testing.assert_allclose(np.asarray(jax.vmap(f)(idx, w)), loop, rtol=1e-6, atol=1e-6)


def test_weighted_histogram_shape_mismatch():
    with pytest.raises(ValueError, match="must match"):
        histogram.weighted_histogram(jnp.zeros(3, jnp.int32), jnp.zeros(4), num_bins=2)


def test_backproject():
    hist = np.arange(12, dtype=np.float32) * 0.5
    idx = np.array([[0, 11], [3, 5]])
    np.testing.assert_array_equal(np.asarray(histogram.backproject(hist, idx)), hist[idx])
    np.testing.assert_array_equal(np.asarray(jax.jit(histogram.backproject)(hist, idx)), hist[idx])
    b = jax.vmap(histogram.backproject, in_axes=(None, 0))(hist, idx)
    np.testing.assert_array_equal(np.asarray(b), hist[idx])
