import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import correlation_filter as cf

H, W = 40, 48  # H != W


def _features_reference(rgb, orientations, cell):
    """The features written out pixel by pixel in numpy (float64)."""
    gray = rgb.astype(np.float64).mean(axis=0) / 255.0
    p = np.pad(gray, 1, mode="edge")
    gx = 0.5 * (p[1:-1, 2:] - p[1:-1, :-2])
    gy = 0.5 * (p[2:, 1:-1] - p[:-2, 1:-1])
    mag = np.hypot(gx, gy)
    chans = np.zeros((orientations,) + gray.shape)
    for y in range(gray.shape[0]):
        for x in range(gray.shape[1]):
            angle = np.arctan2(gy[y, x], gx[y, x]) % np.pi
            pos = angle / np.pi * orientations - 0.5
            k = int(np.floor(pos))
            t = pos - k
            chans[k % orientations, y, x] += (1 - t) * mag[y, x]
            chans[(k + 1) % orientations, y, x] += t * mag[y, x]
    chans /= mag.mean()
    r = cell // 2
    pooled = np.zeros_like(chans)
    for y in range(gray.shape[0]):
        for x in range(gray.shape[1]):
            pooled[:, y, x] = chans[:, max(y - r, 0):y + r + 1, max(x - r, 0):x + r + 1].sum(
                axis=(1, 2))
    stack = np.concatenate([(gray - gray.mean())[None], pooled / cell])
    hann = np.outer(np.hanning(H + 2)[1:-1], np.hanning(W + 2)[1:-1])
    return stack * hann


@pytest.fixture(scope="module")
def scene():
    """(3, 120, 130) smooth random RGB texture in [0, 255]."""
    rng = np.random.default_rng(3)
    noise = rng.uniform(0, 255, (120, 130, 3)).astype(np.float32)
    return np.moveaxis(cv2.GaussianBlur(noise, (0, 0), 1.5), -1, 0)


def test_features_match_reference(scene):
    rgb = scene[:, 10:10 + H, 20:20 + W]
    ref = _features_reference(rgb, 6, 4)
    got = np.asarray(cf.features(rgb, orientations=6, cell=4))
    assert got.shape == (7, H, W)
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-5)
    jitted = jax.jit(cf.features, static_argnames=("orientations", "cell"))
    np.testing.assert_allclose(np.asarray(jitted(rgb, orientations=6, cell=4)), got, rtol=1e-4,
                               atol=1e-6)


def test_features_ignore_contrast_and_brightness_of_the_gradients(scene):
    rgb = scene[:, :H, :W]
    a = np.asarray(cf.features(rgb))
    b = np.asarray(cf.features(0.5 * rgb + 40.0))
    np.testing.assert_allclose(b[1:], a[1:], rtol=1e-4, atol=1e-5)  # orientations: unchanged
    np.testing.assert_allclose(b[0], 0.5 * a[0], rtol=1e-4, atol=1e-6)  # gray: mean removed


def _reference_filter(feats, label, test, lam):
    """MOSSE / DSST with numpy's full complex FFT: A = G conj(X), B = sum |X|^2."""
    x = np.fft.fft2(feats.astype(np.float64))
    g = np.fft.fft2(label.astype(np.float64))
    num = g[None] * np.conj(x)
    den = np.sum(np.abs(x) ** 2, axis=0)
    z = np.fft.fft2(test.astype(np.float64))
    return np.real(np.fft.ifft2(np.sum(num * z, axis=0) / (den + lam * den.mean())))


def test_response_matches_numpy_and_finds_the_shifted_target(scene):
    center = jnp.asarray([23.5, 19.5])
    label = cf.gaussian_label(center, shape=(H, W), sigma=2.0)
    np.testing.assert_allclose(
        np.asarray(label)[19, 23], np.exp(-0.5 / (2 * 2.0**2)), rtol=1e-6)
    x0, y0 = 40, 30
    feats = cf.features(scene[:, y0:y0 + H, x0:x0 + W])
    filt = cf.train(feats, label)
    for dx, dy in ((0, 0), (5, -3), (-7, 4)):
        # the window moves by (-dx, -dy): the target appears shifted by (+dx, +dy)
        test = cf.features(scene[:, y0 - dy:y0 - dy + H, x0 - dx:x0 - dx + W])
        got = np.asarray(cf.response(filt, test, regularization=0.01))
        ref = _reference_filter(np.asarray(feats), np.asarray(label), np.asarray(test), 0.01)
        np.testing.assert_allclose(got, ref, atol=1e-2 * np.abs(ref).max())  # float32 division
        y, x = np.unravel_index(np.argmax(got), got.shape)
        assert abs(x - (23.5 + dx)) <= 0.5 and abs(y - (19.5 + dy)) <= 0.5, (dx, dy, x, y)


def test_blend_is_the_running_mean(scene):
    feats = cf.features(scene[:, :H, :W])
    a = cf.train(feats, cf.gaussian_label(jnp.asarray([10.0, 12.0]), shape=(H, W), sigma=2.0))
    b = cf.train(feats, cf.gaussian_label(jnp.asarray([30.0, 20.0]), shape=(H, W), sigma=2.0))
    for rate in (0.0, 0.25, 1.0):
        got = cf.blend(a, b, rate)
        np.testing.assert_allclose(np.asarray(got.numerator),
                                   (1 - rate) * np.asarray(a.numerator)
                                   + rate * np.asarray(b.numerator), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(np.asarray(got.denominator),
                                   (1 - rate) * np.asarray(a.denominator)
                                   + rate * np.asarray(b.denominator), rtol=1e-5)
