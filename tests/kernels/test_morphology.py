import cv2
import jax
import numpy as np
import pytest

from jvtrack.kernels import morphology


def _mask(seed=0, shape=(29, 37), p=0.6):
    return np.random.default_rng(seed).random(shape) < p


@pytest.mark.parametrize("size", [1, 3, 4, 5])
def test_matches_cv2(size):
    m = _mask(size)
    k = np.ones((size, size), np.uint8)
    u8 = m.astype(np.uint8)
    cases = {
        morphology.erode: cv2.erode(u8, k),
        morphology.dilate: cv2.dilate(u8, k),
        morphology.opening: cv2.morphologyEx(u8, cv2.MORPH_OPEN, k),
        morphology.closing: cv2.morphologyEx(u8, cv2.MORPH_CLOSE, k),
    }
    for fn, ref in cases.items():
        got = np.asarray(fn(m, size=size))
        assert got.dtype == np.bool_
        np.testing.assert_array_equal(got, ref.astype(bool), err_msg=f"{fn.__name__} size {size}")


def test_jit_vmap():
    ms = np.stack([_mask(7, (12, 10)), _mask(8, (12, 10))])
    f = lambda m: morphology.opening(m, size=3)
    loop = np.stack([np.asarray(f(m)) for m in ms])
    np.testing.assert_array_equal(np.asarray(jax.vmap(f)(ms)), loop)
    np.testing.assert_array_equal(np.asarray(jax.jit(f)(ms[0])), loop[0])


def test_bad_input():
    with pytest.raises(ValueError, match="mask"):
        morphology.erode(np.zeros((2, 2, 2), bool), size=3)
    with pytest.raises(ValueError, match="size"):
        morphology.dilate(np.zeros((2, 2), bool), size=0)
