import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import color_space


def _rgb(seed=0, shape=(37, 53, 3)):
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, shape, dtype=np.uint8)
    rgb[0, :6] = [
        [0, 0, 0],
        [255, 255, 255],
        [128, 128, 128],
        [255, 0, 0],
        [0, 255, 0],
        [0, 0, 255],
    ]
    rgb[1, :3] = [[255, 0, 1], [10, 0, 10], [0, 10, 10]]  # hue near 360, magenta, cyan
    return rgb


def test_rgb_to_hsv_matches_cv2():
    rgb = _rgb()
    ref = cv2.cvtColor(rgb.astype(np.float32) / 255.0, cv2.COLOR_RGB2HSV)
    ref[..., 0] = np.mod(ref[..., 0] / 360.0, 1.0)
    got = np.asarray(color_space.rgb_to_hsv(rgb))
    assert got.dtype == np.float32 and got.shape == rgb.shape
    assert np.all((got[..., 0] >= 0) & (got[..., 0] < 1))
    dh = np.abs(got[..., 0] - ref[..., 0])
    np.testing.assert_array_less(np.minimum(dh, 1 - dh), 1e-5)
    np.testing.assert_allclose(got[..., 1:], ref[..., 1:], atol=1e-5)


def test_hsv_bin_index_hand_cases():
    hsv = jnp.array([[0.0, 0.0, 0.0], [0.999, 1.0, 1.0], [0.5, 0.5, 0.5], [1.2, -0.1, 0.39]])
    got = np.asarray(color_space.hsv_bin_index(hsv, bins=(12, 12, 5)))
    expect = [0, (11 * 12 + 11) * 5 + 4, (6 * 12 + 6) * 5 + 2, (11 * 12 + 0) * 5 + 1]
    np.testing.assert_array_equal(got, expect)
    assert got.dtype == np.int32


def test_bin_index_matches_numpy_digitize():
    hsv = np.asarray(color_space.rgb_to_hsv(_rgb(1)))
    idx = [
        np.clip(np.floor(hsv[..., c] * n), 0, n - 1).astype(int) for c, n in enumerate((12, 12, 5))
    ]
    ref = np.ravel_multi_index(idx, (12, 12, 5))
    np.testing.assert_array_equal(np.asarray(color_space.hsv_bin_index(hsv)), ref)


def test_jit_and_vmap():
    rgb = np.stack([_rgb(2, (8, 9, 3)), _rgb(3, (8, 9, 3))])
    f = lambda x: color_space.hsv_bin_index(color_space.rgb_to_hsv(x))
    eager = np.stack([np.asarray(f(x)) for x in rgb])
    np.testing.assert_array_equal(np.asarray(jax.jit(f)(rgb[0])), eager[0])
    np.testing.assert_array_equal(np.asarray(jax.vmap(f)(rgb)), eager)


def test_rgb_bin_index_equals_hsv_route_for_both_layouts():
    rng = np.random.default_rng(4)
    rgb = np.concatenate(
        [
            _rgb(4).reshape(-1, 3).astype(np.float32),
            rng.uniform(0, 255, (499, 3)).astype(np.float32),
        ]
    )  # bilinear-like floats
    ref = np.asarray(color_space.hsv_bin_index(color_space.rgb_to_hsv(rgb), bins=(12, 12, 5)))
    np.testing.assert_array_equal(np.asarray(color_space.rgb_bin_index(rgb, bins=(12, 12, 5))), ref)
    planar = np.ascontiguousarray(rgb.T)
    got = jax.jit(lambda x: color_space.rgb_bin_index(x, bins=(12, 12, 5), channel_axis=0))(planar)
    np.testing.assert_array_equal(np.asarray(got), ref)
    batched = jax.vmap(lambda x: color_space.rgb_bin_index(x, bins=(16, 16, 16)))(
        rgb.reshape(2, -1, 3))
    ref16 = np.asarray(color_space.hsv_bin_index(color_space.rgb_to_hsv(rgb), bins=(16, 16, 16)))
    np.testing.assert_array_equal(np.asarray(batched).reshape(-1), ref16)


def test_rgb_bin_index_rejects_wrong_channel_count():
    with pytest.raises(ValueError, match="3 channels"):
        color_space.rgb_bin_index(np.zeros((4, 5, 4), np.uint8))
