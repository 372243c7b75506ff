"""The color tracker's correlation filter on gray frames (jvtrack.trackers.filter_fallback):
where it finds a shifted and a scaled target, against the shifts and scales that made them."""
import cv2
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.trackers import filter_fallback

HW = (160, 200)
BOX = np.array([80.0, 60.0, 40.0, 32.0], np.float32)  # the target, image px
GEOMETRY = dict(ratio=2.5, n=120, cell=4)
SCALES = jnp.asarray([0.98, 1.0, 1.02], jnp.float32)


def _scene():
    """(H, W) float32 smooth random texture (blurred noise), the same every run."""
    noise = np.random.default_rng(0).uniform(0, 255, HW).astype(np.float32)
    texture = cv2.GaussianBlur(noise, (0, 0), 2.0)
    return (texture - texture.min()) / np.ptp(texture) * 200 + 25


def _frame(gray, shift=(0.0, 0.0), scale=1.0):
    """(H, W, 3) uint8 gray frame: the texture scaled about the box's center and shifted."""
    cx, cy = BOX[0] + BOX[2] / 2 - 0.5, BOX[1] + BOX[3] / 2 - 0.5
    m = np.array([[scale, 0, cx * (1 - scale) + shift[0]],
                  [0, scale, cy * (1 - scale) + shift[1]]], np.float32)
    moved = cv2.warpAffine(gray, m, HW[::-1], flags=cv2.INTER_CUBIC,
                           borderMode=cv2.BORDER_REFLECT)
    return np.repeat(np.clip(np.round(moved), 0, 255).astype(np.uint8)[..., None], 3, axis=-1)


@pytest.mark.parametrize("shift", [(3.4, -2.2), (-6.0, 4.5), (0.7, 0.3)])
def test_finds_a_shifted_target_within_a_pixel(shift):
    gray = _scene()
    hw = jnp.asarray(HW, jnp.int32)
    filt = filter_fallback.train(_frame(gray), jnp.asarray(BOX), hw, sigma=0.1, **GEOMETRY)
    found = filter_fallback.locate(filt, _frame(gray, shift), jnp.asarray(BOX), hw, SCALES,
                                   regularization=0.01, **GEOMETRY)
    moved = np.asarray(found.box[:2] + found.box[2:] / 2) - (BOX[:2] + BOX[2:] / 2)
    np.testing.assert_allclose(moved, shift, atol=1.0)
    assert float(found.box[2]) == pytest.approx(BOX[2], rel=0.03)


@pytest.mark.parametrize("scale, index", [(0.94, 0), (1.06, 2)])
def test_the_highest_peak_picks_the_scale(scale, index):
    """A target grown or shrunk by 6 % is answered best by the box scaled the same way. (The
    peak is not exact in scale: on this texture the unchanged target answers a box 2 % smaller
    slightly better, 0.841 against 0.827; decision record 54.)"""
    gray = _scene()
    hw = jnp.asarray(HW, jnp.int32)
    filt = filter_fallback.train(_frame(gray), jnp.asarray(BOX), hw, sigma=0.1, **GEOMETRY)
    found = filter_fallback.locate(filt, _frame(gray, scale=scale), jnp.asarray(BOX), hw,
                                   jnp.asarray([0.94, 1.0, 1.06], jnp.float32),
                                   regularization=0.01, **GEOMETRY)
    np.testing.assert_allclose(np.asarray(found.box[2:]),
                               BOX[2:] * [0.94, 1.0, 1.06][index], rtol=1e-5)
