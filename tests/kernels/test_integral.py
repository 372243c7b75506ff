import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import integral

ii_jit = jax.jit(integral.integral_image)


def test_integral_matches_cv2():
    rng = np.random.default_rng(0)
    x = rng.random((23, 31)).astype(np.float32)
    ref = cv2.integral(x.astype(np.float64))
    got = np.asarray(ii_jit(x))
    assert got.shape == (24, 32)
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-4)
    u8 = rng.integers(0, 256, (4, 3), dtype=np.uint8)
    eager = np.asarray(integral.integral_image(u8))  # eager == jit, on a tiny input (eager is slow)
    np.testing.assert_array_equal(eager, cv2.integral(u8))
    np.testing.assert_array_equal(np.asarray(ii_jit(u8)), eager)


def test_box_sums_against_slices():
    rng = np.random.default_rng(1)
    x = rng.random((17, 21)).astype(np.float32)
    ii = ii_jit(x)
    rects = np.array(
        [[0, 0, 21, 17], [3, 4, 10, 9], [-5, -2, 4, 30], [10, 10, 10, 10], [8, 3, 5, 12]]
    )
    got = np.asarray(integral.box_sums(ii, rects[:, 0], rects[:, 1], rects[:, 2], rects[:, 3]))
    for (x0, y0, x1, y1), g in zip(rects, got):
        x0c, x1c = np.clip([x0, x1], 0, 21)
        y0c, y1c = np.clip([y0, y1], 0, 17)
        np.testing.assert_allclose(g, x[y0c:y1c, x0c:x1c].sum(), rtol=1e-5, atol=1e-5)


def test_vmap_equals_loop():
    rng = np.random.default_rng(2)
    xs = rng.random((3, 6, 5)).astype(np.float32)
    f = jax.jit(lambda x: integral.box_sums(integral.integral_image(x), 1, 1, 4, 5))
    loop = np.array([np.asarray(f(x)) for x in xs])
    np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(f))(xs)), loop, rtol=1e-6)


def test_integral_rejects_3d():
    with pytest.raises(ValueError, match="H, W"):
        integral.integral_image(jnp.zeros((2, 3, 3)))
