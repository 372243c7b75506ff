import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import correlation_filter as cf
from jvtrack.kernels import filters

H, W = 40, 48  # H != W


def _features_reference(rgb, orientations, cell):
    """The features written out pixel by pixel and cell by cell in numpy (float64)."""
    gray = rgb.astype(np.float64).mean(axis=0) / 255.0
    p = np.pad(gray, 1, mode="edge")
    gx = 0.5 * (p[1:-1, 2:] - p[1:-1, :-2])
    gy = 0.5 * (p[2:, 1:-1] - p[:-2, 1:-1])
    mag = np.hypot(gx, gy)
    chans = np.zeros((orientations,) + gray.shape)
    for y in range(gray.shape[0]):
        for x in range(gray.shape[1]):
            theta = np.arctan2(gy[y, x], gx[y, x])
            for k in range(orientations):
                chans[k, y, x] = mag[y, x] * max(np.cos(2 * (theta - k * np.pi / orientations)),
                                                 0.0)
    chans /= mag.mean()
    stack = np.concatenate([(gray - gray.mean())[None], chans])
    h, w = gray.shape[0] // cell, gray.shape[1] // cell
    pooled = np.zeros((stack.shape[0], h, w))
    for i in range(h):
        for j in range(w):
            pooled[:, i, j] = stack[:, cell * i:cell * (i + 1), cell * j:cell * (j + 1)].mean(
                axis=(1, 2))
    hann = np.outer(np.hanning(h + 2)[1:-1], np.hanning(w + 2)[1:-1])
    return pooled * hann


@pytest.fixture(scope="module")
def scene():
    """(3, 120, 130) smooth random RGB texture in [0, 255]."""
    rng = np.random.default_rng(3)
    noise = rng.uniform(0, 255, (120, 130, 3)).astype(np.float32)
    return np.moveaxis(cv2.GaussianBlur(noise, (0, 0), 1.5), -1, 0)


def test_features_match_reference(scene):
    rgb = scene[:, 10:10 + H, 20:20 + W]
    for cell in (1, 4):
        ref = _features_reference(rgb, 6, cell)
        got = np.asarray(cf.features(rgb, orientations=6, cell=cell))
        assert got.shape == (7, H // cell, W // cell)
        np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-5)
    jitted = jax.jit(cf.features, static_argnames=("orientations", "cell"))
    np.testing.assert_allclose(np.asarray(jitted(rgb, orientations=6, cell=4)), got, rtol=1e-4,
                               atol=1e-6)
    with pytest.raises(ValueError, match="multiple of the cell"):
        cf.features(rgb[:, :, :-1], cell=4)


def test_features_ignore_contrast_and_brightness_of_the_gradients(scene):
    rgb = scene[:, :H, :W]
    a = np.asarray(cf.features(rgb))
    b = np.asarray(cf.features(0.5 * rgb + 40.0))
    np.testing.assert_allclose(b[1:], a[1:], rtol=1e-4, atol=1e-5)  # orientations: unchanged
    np.testing.assert_allclose(b[0], 0.5 * a[0], rtol=1e-4, atol=1e-6)  # gray: mean removed


def test_cells_and_bilinear_samples():
    """Window px 1.5 and 5.5 are the centers of cells 0 and 1 (cell 4); a bilinear sample of a
    linear ramp is the ramp's value, clamped at the borders."""
    np.testing.assert_allclose(np.asarray(cf.to_cells(jnp.asarray([[1.5, 5.5], [3.5, 1.5]]))),
                               [[0.0, 1.0], [0.5, 0.0]])
    y, x = np.mgrid[0:5, 0:6].astype(np.float32)
    ramp = jnp.asarray(2.0 * x + 3.0 * y)
    points = jnp.asarray([[0.0, 0.0], [2.25, 1.5], [4.9, 3.99], [7.0, -1.0]])
    np.testing.assert_allclose(np.asarray(cf.sample(ramp, points)),
                               [0.0, 2 * 2.25 + 3 * 1.5, 2 * 4.9 + 3 * 3.99, 2 * 5.0 + 0.0],
                               rtol=1e-6)


def _label(center):
    """(H, W) Gaussian label of sigma 2 px peaked at ``center`` (x, y)."""
    return filters.gaussian_window(H, W, sigma_y=2.0, sigma_x=2.0, center=center)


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
    label = _label(center)
    np.testing.assert_allclose(
        np.asarray(label)[19, 23], np.exp(-0.5 / (2 * 2.0**2)), rtol=1e-6)
    x0, y0 = 40, 30
    feats = cf.features(scene[:, y0:y0 + H, x0:x0 + W], cell=1)
    filt = cf.train(feats, label)
    for dx, dy in ((0, 0), (5, -3), (-7, 4)):
        # the window moves by (-dx, -dy): the target appears shifted by (+dx, +dy)
        test = cf.features(scene[:, y0 - dy:y0 - dy + H, x0 - dx:x0 - dx + W], cell=1)
        got = np.asarray(cf.response(filt, test, regularization=0.01))
        ref = _reference_filter(np.asarray(feats), np.asarray(label), np.asarray(test), 0.01)
        np.testing.assert_allclose(got, ref, atol=1e-2 * np.abs(ref).max())  # float32 division
        y, x = np.unravel_index(np.argmax(got), got.shape)
        assert abs(x - (23.5 + dx)) <= 0.5 and abs(y - (19.5 + dy)) <= 0.5, (dx, dy, x, y)


def test_blend_is_the_running_mean(scene):
    feats = cf.features(scene[:, :H, :W], cell=1)
    a = cf.train(feats, _label(jnp.asarray([10.0, 12.0])))
    b = cf.train(feats, _label(jnp.asarray([30.0, 20.0])))
    for rate in (0.0, 0.25, 1.0):
        got = cf.blend(a, b, rate)
        np.testing.assert_allclose(np.asarray(got.numerator),
                                   (1 - rate) * np.asarray(a.numerator)
                                   + rate * np.asarray(b.numerator), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(np.asarray(got.denominator),
                                   (1 - rate) * np.asarray(a.denominator)
                                   + rate * np.asarray(b.denominator), rtol=1e-5)


@pytest.mark.parametrize("x0, y0", [(10.3, 7.75), (4.5, 12.0), (0.2, 19.6), (23.0, 0.0)])
def test_refined_peak_is_the_vertex_of_a_parabola(x0, y0):
    """On a separable parabola peaked at fractional (x0, y0) the refinement is exact (the
    vertex through three samples); wrapped at the borders, where the response is circular."""
    h, w = 20, 24
    dx = (np.arange(w) - x0 + w / 2) % w - w / 2  # cyclic distances
    dy = (np.arange(h) - y0 + h / 2) % h - h / 2
    response = 10.0 - 0.3 * dy[:, None] ** 2 - 0.2 * dx[None, :] ** 2
    peak = cf.refined_peak(jnp.asarray(response, jnp.float32))
    want = np.array([x0, y0]) % [w, h]
    got = np.asarray(peak.center)
    np.testing.assert_allclose((got - want + [w / 2, h / 2]) % [w, h] - [w / 2, h / 2], 0,
                               atol=1e-3)
    assert float(peak.score) == pytest.approx(response.max(), rel=1e-6)


def test_from_cells_inverts_to_cells():
    points = jnp.asarray([[0.0, 0.0], [1.5, 5.5], [13.25, 7.0]])
    for cell in (1, 4, 6):
        np.testing.assert_allclose(np.asarray(cf.from_cells(cf.to_cells(points, cell=cell),
                                                            cell=cell)), points, atol=1e-5)
    np.testing.assert_allclose(np.asarray(cf.from_cells(jnp.asarray([2.0, 0.0]), cell=4)),
                               [9.5, 1.5])  # cell 2 spans px 8..11, cell 0 px 0..3


def test_train_at_is_the_label_at_the_center_and_the_share_of_the_mask(scene):
    """``train_at`` by hand: the Gaussian label peaked at the center's cell coordinates, and
    each cell's features times the share of its pixels in the mask (here the left 10 px of the
    window: cells 0 and 1 whole, cell 2 half)."""
    feats = cf.features(jnp.asarray(scene[:, :H, :W]), cell=4)
    h, w = feats.shape[-2:]
    learn = np.zeros((h * 4, w * 4), bool)
    learn[:, :10] = True
    center = jnp.asarray([9.0, 17.0])
    got = cf.train_at(feats, jnp.asarray(learn), center, sigma=1.5, cell=4)
    share = np.zeros((h, w), np.float32)
    share[:, :2], share[:, 2] = 1.0, 0.5
    label = filters.gaussian_window(h, w, sigma_y=1.5, sigma_x=1.5, center=cf.to_cells(center))
    want = cf.train(feats * share, label)
    np.testing.assert_allclose(np.asarray(got.numerator), np.asarray(want.numerator), atol=1e-5)
    np.testing.assert_allclose(np.asarray(got.denominator), np.asarray(want.denominator),
                               rtol=1e-6)
