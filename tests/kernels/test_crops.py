import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import crops

crop_jit = jax.jit(crops.crop_resize, static_argnames=("out_hw", "channels_first", "interpolation"))


def _image(seed=0, shape=(40, 56, 3)):
    return np.random.default_rng(seed).integers(0, 256, shape, dtype=np.uint8)


def test_whole_image_equals_cv2_resize():
    img = _image()
    for oh, ow in [(20, 28), (80, 100)]:
        ref = cv2.resize(img.astype(np.float32), (ow, oh), interpolation=cv2.INTER_LINEAR)
        got, inside = crop_jit(img, jnp.array([0.0, 0.0, 56.0, 40.0]), out_hw=(oh, ow))
        np.testing.assert_allclose(np.asarray(got), ref, atol=1e-3)
        assert bool(np.all(np.asarray(inside)))


def test_nearest_equals_cv2_inter_nearest_exact():
    img = _image(5)
    # sizes whose sample centers never fall exactly on a pixel edge (where rounding may differ)
    for oh, ow in [(16, 24), (64, 80)]:
        ref = cv2.resize(img, (ow, oh), interpolation=cv2.INTER_NEAREST_EXACT)
        got, _ = crop_jit(
            img, jnp.array([0.0, 0.0, 56.0, 40.0]), out_hw=(oh, ow), interpolation="nearest"
        )
        np.testing.assert_array_equal(np.asarray(got), ref.astype(np.float32))
    with pytest.raises(ValueError, match="interpolation"):
        crops.crop_resize(
            img, jnp.array([0.0, 0.0, 8.0, 8.0]), out_hw=(4, 4), interpolation="cubic"
        )


def test_channels_first_is_the_transposed_crop():
    img = _image(6)
    box = jnp.array([3.3, -2.1, 30.7, 25.2])
    for interpolation in ("linear", "nearest"):
        hwc, inside = crop_jit(img, box, out_hw=(9, 11), interpolation=interpolation)
        chw, inside2 = crop_jit(
            img, box, out_hw=(9, 11), interpolation=interpolation, channels_first=True
        )
        np.testing.assert_array_equal(np.asarray(chw), np.moveaxis(np.asarray(hwc), -1, 0))
        np.testing.assert_array_equal(np.asarray(inside), np.asarray(inside2))


def test_sub_window_matches_cv2_resize_of_slice():
    img = _image(1)
    # integer box: the crop of the slice resized equals our crop where samples stay inside it
    box = np.array([10.0, 5.0, 24.0, 16.0])
    ref = cv2.resize(img[5:21, 10:34].astype(np.float32), (12, 8), interpolation=cv2.INTER_LINEAR)
    got, _ = crop_jit(img, jnp.asarray(box), out_hw=(8, 12))
    # downscaling by 2: samples fall exactly between pixels, never at the slice border
    np.testing.assert_allclose(np.asarray(got), ref, atol=1e-3)


def test_outside_mask_and_padding_not_sampled():
    img = _image(2, (20, 30, 3))
    padded = np.zeros((32, 40, 3), np.uint8)
    padded[:20, :30] = img
    box = jnp.array([20.0, 10.0, 20.0, 20.0])
    a, ia = crop_jit(padded, box, out_hw=(10, 10), image_hw=jnp.array([20, 30]))
    b, ib = crop_jit(img, box, out_hw=(10, 10), image_hw=jnp.array([20, 30]))
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-4)
    np.testing.assert_array_equal(np.asarray(ia), np.asarray(ib))
    # sample centers at x = 20.5 + 2 j and y = 10.5 + 2 i: inside for x < 29.5, y < 19.5
    expect = (np.arange(10) < 5)[:, None] & (np.arange(10) < 5)[None, :]
    np.testing.assert_array_equal(np.asarray(ia), expect)


def test_jit_vmap_and_gray():
    img = _image(3, (16, 18))
    boxes = jnp.array([[1.0, 2.0, 10.0, 9.0], [-3.0, 4.5, 12.3, 7.7]])
    f = lambda b: crops.crop_resize(img, b, out_hw=(6, 7))
    loop = [f(b) for b in boxes]
    v = jax.jit(jax.vmap(f))(boxes)
    j = jax.jit(f)(boxes[1])
    for k in range(2):
        np.testing.assert_allclose(np.asarray(v[0][k]), np.asarray(loop[k][0]), atol=1e-3)
        np.testing.assert_array_equal(np.asarray(v[1][k]), np.asarray(loop[k][1]))
    np.testing.assert_allclose(np.asarray(j[0]), np.asarray(loop[1][0]), atol=1e-3)
    with pytest.raises(ValueError, match="crop_resize"):
        crops.crop_resize(np.zeros((2, 2, 2, 2)), boxes[0], out_hw=(2, 2))


def test_bilinear_crop_differentiable_in_image_and_box():
    img = jnp.asarray(_image(7, (20, 30, 3)), jnp.float32)
    box = jnp.array([2.45, 1.85, 15.1, 13.3])  # every sample >= 0.14 px from a pixel center
    f = lambda im, b: jnp.sum(crops.crop_resize(im, b, out_hw=(8, 9))[0] ** 2)
    g_img, g_box = jax.grad(f, argnums=(0, 1))(img, box)
    assert np.isfinite(np.asarray(g_img)).all() and float(jnp.sum(jnp.abs(g_img))) > 0
    for k in range(4):  # central differences (no sample crosses a pixel center within +-eps)
        e = jnp.zeros(4).at[k].set(1e-2)
        fd = (f(img, box + e) - f(img, box - e)) / 2e-2
        np.testing.assert_allclose(float(g_box[k]), float(fd), rtol=2e-3, atol=1.0)
