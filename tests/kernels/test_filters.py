import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import filters


def test_kernel_matches_cv2():
    for sigma, r in [(1.0, 3), (2.5, 7), (0.8, 2)]:
        ref = cv2.getGaussianKernel(2 * r + 1, sigma)[:, 0]
        np.testing.assert_allclose(
            np.asarray(filters.gaussian_kernel1d(sigma, radius=r)), ref, atol=1e-6
        )


@pytest.mark.parametrize("shape", [(21, 30), (18, 25, 3)])
def test_blur_matches_cv2(shape):
    x = np.random.default_rng(0).random(shape).astype(np.float32)
    for sigma in [1.0, 1.7]:
        r = int(np.ceil(4 * sigma))
        ref = cv2.GaussianBlur(x, (2 * r + 1, 2 * r + 1), sigma, borderType=cv2.BORDER_REFLECT_101)
        got = np.asarray(filters.gaussian_blur(x, sigma=sigma))
        np.testing.assert_allclose(got, ref, atol=1e-5)


def test_blur_jit_vmap_traced_sigma():
    xs = np.random.default_rng(1).random((2, 12, 13)).astype(np.float32)
    f = lambda x, s: filters.gaussian_blur(x, sigma=s, radius=3)
    loop = np.stack([np.asarray(f(x, 1.2)) for x in xs])
    np.testing.assert_allclose(np.asarray(jax.jit(f)(xs[0], 1.2)), loop[0], atol=1e-6)
    np.testing.assert_allclose(np.asarray(jax.vmap(f, in_axes=(0, None))(xs, 1.2)), loop, atol=1e-6)
    with pytest.raises(ValueError, match="radius"):
        filters.gaussian_blur(xs[0], sigma=5.0)


def test_gaussian_window():
    g = np.asarray(filters.gaussian_window(5, 8, sigma_y=1.5, sigma_x=3.0))
    y, x = np.mgrid[0:5, 0:8]
    ref = np.exp(-((y - 2) ** 2 / (2 * 1.5**2) + (x - 3.5) ** 2 / (2 * 9.0)))
    np.testing.assert_allclose(g, ref, rtol=1e-6)
    gj = jax.jit(filters.gaussian_window, static_argnums=(0, 1))(5, 8, sigma_y=1.5, sigma_x=3.0)
    np.testing.assert_allclose(np.asarray(gj), g, rtol=1e-6)
    # off center, at a traced (x, y) peak
    at = jax.jit(lambda c: filters.gaussian_window(5, 8, sigma_y=1.5, sigma_x=3.0, center=c))(
        jnp.asarray([1.25, 3.0]))
    ref = np.exp(-((y - 3.0) ** 2 / (2 * 1.5**2) + (x - 1.25) ** 2 / (2 * 9.0)))
    np.testing.assert_allclose(np.asarray(at), ref, rtol=1e-6)


def test_separable_filter_matches_cv2_borders():
    x = np.random.default_rng(2).random((15, 17)).astype(np.float32)
    taps = np.array([0.1, 0.5, 0.3, 0.2, -0.1], np.float32)
    for border, cv_border in (
        ("reflect", cv2.BORDER_REFLECT_101),
        ("constant", cv2.BORDER_CONSTANT),
    ):
        ref = cv2.sepFilter2D(x, -1, taps, taps, borderType=cv_border)
        got = np.asarray(filters.separable_filter(x, jnp.asarray(taps), border=border))
        np.testing.assert_allclose(got, ref, atol=1e-5)
    with pytest.raises(ValueError, match="border"):
        filters.separable_filter(x, jnp.asarray(taps), border="wrap")
