"""Intensity, gradient orientation and magnitude planes and their bins against cv2 / numpy."""

import cv2
import jax
import numpy as np
import pytest

from jvtrack.kernels import intensity_gradient


def _image(seed=0):
    return np.random.default_rng(seed).integers(0, 256, size=(24, 32, 3), dtype=np.uint8)


def _reference(rgb):
    """The three planes in float64 numpy: BT.601 luma, central differences (edge repeated)."""
    intensity = rgb.astype(np.float64) @ np.array([0.299, 0.587, 0.114]) / 255.0
    padded = np.pad(intensity, 1, mode="edge")
    gx = 0.5 * (padded[1:-1, 2:] - padded[1:-1, :-2])
    gy = 0.5 * (padded[2:, 1:-1] - padded[:-2, 1:-1])
    m = np.hypot(gx, gy)
    orientation = np.mod(np.arctan2(gy, gx), np.pi) / np.pi
    return intensity, orientation, m / (m + m.mean()), m


def test_planes_match_numpy_and_cv2_gray():
    rgb = _image()
    got = [np.asarray(p) for p in intensity_gradient.planes(rgb)]
    intensity, orientation, magnitude, m = _reference(rgb)
    np.testing.assert_allclose(got[0], intensity, atol=1e-6)
    # cv2's RGB2GRAY is the same weighted sum rounded to uint8
    np.testing.assert_allclose(got[0] * 255, cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), atol=0.5 + 1e-3)
    moving = m > 1e-3  # orientation is defined where there is a gradient
    diff = np.abs(got[1] - orientation)[moving]
    np.testing.assert_array_less(np.minimum(diff, 1 - diff), 1e-5)  # cyclic: 0 and 1 meet
    np.testing.assert_allclose(got[2], magnitude, atol=1e-5)
    assert 0 <= got[1].min() and got[1].max() < 1 and 0 <= got[2].min() and got[2].max() < 1


def test_planes_channel_axis_and_hand_edges():
    """A vertical edge has orientation 0 (gradient along x), a horizontal one 1/2; a flat image
    has magnitude 0. Channel-first input gives the same planes."""
    rgb = _image(1)
    first = intensity_gradient.planes(np.moveaxis(rgb, -1, 0), channel_axis=0)
    last = intensity_gradient.planes(rgb)
    for a, b in zip(first, last):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    vertical = np.zeros((8, 8, 3), np.uint8)
    vertical[:, 4:] = 200
    _, orientation, magnitude = (np.asarray(p) for p in intensity_gradient.planes(vertical))
    assert np.all(orientation[:, 3:5] == 0) and np.all(magnitude[:, 3:5] > 0.5)
    horizontal = vertical.transpose(1, 0, 2)
    _, orientation, _ = (np.asarray(p) for p in intensity_gradient.planes(horizontal))
    np.testing.assert_allclose(orientation[3:5, :], 0.5, atol=1e-6)
    flat = np.asarray(intensity_gradient.planes(np.full((8, 8, 3), 90, np.uint8))[2])
    assert np.all(flat == 0)


def test_gradient_bin_index_is_the_flat_index_of_the_planes():
    rgb = _image(2)
    bins = (12, 12, 5)
    got = np.asarray(jax.jit(lambda x: intensity_gradient.gradient_bin_index(x, bins=bins))(rgb))
    intensity, orientation, magnitude = (np.asarray(p) for p in intensity_gradient.planes(rgb))
    level = [np.clip(np.floor(p * n), 0, n - 1).astype(int)
             for p, n in zip((intensity, orientation, magnitude), bins)]
    np.testing.assert_array_equal(got, (level[0] * bins[1] + level[1]) * bins[2] + level[2])
    assert got.dtype == np.int32 and got.min() >= 0 and got.max() < np.prod(bins)


def test_planes_reject_wrong_channels():
    with pytest.raises(ValueError, match="3 channels"):
        intensity_gradient.planes(np.zeros((8, 8, 4), np.uint8))
