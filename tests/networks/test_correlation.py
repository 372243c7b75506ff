"""The Siamese correlation localizer: response against a numpy reference, the peak's
coordinates, the zoom and the size change."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.networks import correlation

# compiled once for the module (per shape and static arguments)
SCALE_CHANGE = jax.jit(correlation.scale_change, static_argnames=("scales", "fit"))
RESPONSE = jax.jit(correlation.response)


def _smooth_map(seed, n=12, channels=8):
    """A random (n, n, channels) float32 map smoothed over cells (features vary smoothly)."""
    x = np.random.default_rng(seed).normal(size=(n + 4, n + 4, channels))
    k = np.array([1.0, 2.0, 3.0, 2.0, 1.0]) / 9.0
    x = np.apply_along_axis(lambda a: np.convolve(a, k, "valid"), 0, x)
    x = np.apply_along_axis(lambda a: np.convolve(a, k, "valid"), 1, x)
    return x.astype(np.float32)


def test_response_matches_numpy(ncc_parts):
    search = _smooth_map(0)
    templ = _smooth_map(1)[3:9, 2:8]
    got = jax.jit(correlation.response)(search, templ)
    prod, energy, t_energy = ncc_parts(search, templ)
    np.testing.assert_allclose(got, prod / (np.sqrt(energy * t_energy) + 1e-6), atol=1e-5)
    assert got.shape == (13, 13)


def test_unmoved_and_shifted_targets_peak_where_they_are():
    """The template of a map peaks on itself at the window's center, and a target moved by
    (-3, +2) cells peaks 3/12 left of it and 2/12 below (window fractions)."""
    m = _smooth_map(2)
    templ = correlation.template(m)
    assert templ.shape == (6, 6, 8)
    np.testing.assert_allclose(
        correlation.peak(correlation.response(m, templ), window_influence=0.0), [0.5, 0.5])
    moved = np.roll(m, (2, -3), axis=(0, 1))
    got = correlation.peak(correlation.response(moved, templ), window_influence=0.0)
    np.testing.assert_allclose(got, [0.5 - 3 / 12, 0.5 + 2 / 12], atol=1e-6)
    # a cosine window of weight 1 overrides the response: the center
    np.testing.assert_allclose(correlation.peak(correlation.response(moved, templ),
                                                window_influence=1.0), [0.5, 0.5])


def test_peak_between_cells():
    """A smooth bump centered between cells is found within a quarter cell (UPSAMPLE = 4)."""
    n = 13
    yy, xx = np.mgrid[0:n, 0:n]
    bump = np.exp(-((xx - 7.5) ** 2 + (yy - 3.25) ** 2) / 4.0).astype(np.float32)
    got = np.asarray(correlation.peak(jnp.asarray(bump), window_influence=0.0))
    np.testing.assert_allclose(got, [7.5 / 12, 3.25 / 12], atol=0.25 / 12)


def test_zoom_about_the_center():
    m = _smooth_map(3)
    np.testing.assert_allclose(correlation.zoomed(m, 1.0), m, atol=1e-5)
    point = np.zeros((12, 12, 1), np.float32)
    point[6:8, 6:8] = 1.0  # centered on the corner (7, 7): a cell from the center (6, 6)
    big = np.asarray(correlation.zoomed(point, 1.5))[..., 0]
    yy, xx = np.mgrid[0:12, 0:12] + 0.5
    center = [(big * xx).sum() / big.sum(), (big * yy).sum() / big.sum()]
    np.testing.assert_allclose(center, [7.5, 7.5], atol=0.05)  # 6 + 1.5 * 1
    small = np.asarray(correlation.zoomed(point, 0.5))[..., 0]
    center = [(small * xx).sum() / small.sum(), (small * yy).sum() / small.sum()]
    np.testing.assert_allclose(center, [6.5, 6.5], atol=0.05)  # 6 + 1 / 2


def _blobs(seed, zoom=1.0, n=12, channels=8, count=10):
    """(n, n, channels) float32 samples of a continuous map (each channel a sum of Gaussian
    blobs, sigma one cell) magnified ``zoom`` times about the map's center."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, n, size=(channels, count, 2))
    amp = rng.uniform(0.5, 1.5, size=(channels, count))
    yy, xx = np.mgrid[0:n, 0:n] + 0.5
    x, y = n / 2 + (xx - n / 2) / zoom, n / 2 + (yy - n / 2) / zoom
    d2 = (x - pos[..., 0, None, None]) ** 2 + (y - pos[..., 1, None, None]) ** 2
    return (amp[..., None, None] * np.exp(-d2 / 2)).sum(1).transpose(1, 2, 0).astype(np.float32)


@pytest.mark.parametrize("change", [1 / 1.25, 1.0, 1.25])
def test_scale_change_finds_a_grown_or_shrunk_target(change):
    templ = correlation.template(_blobs(4))
    search = _blobs(4, change)
    resp = RESPONSE(search, templ)
    got = SCALE_CHANGE(search, templ, resp, step=jnp.float32(1.25),
                                   penalty=jnp.float32(0.99))
    assert float(got) == pytest.approx(change)
    # a penalty of 0 keeps the size whatever the response says
    kept = SCALE_CHANGE(search, templ, resp, step=jnp.float32(1.25),
                                    penalty=jnp.float32(0.0))
    assert float(kept) == 1.0


@pytest.mark.parametrize("between", [0.4, 0.6, -0.4, -0.6])
def test_parabola_reads_a_change_between_two_tried_sizes(between):
    """A target grown ``1.25 ** between`` (between two tried sizes, step 1.25): the parabola's
    change lies between those two, and closer to the truth (in log scale) than the best of
    three, which can only give one of them."""
    templ = correlation.template(_blobs(4))
    search = _blobs(4, 1.25**between)
    resp = RESPONSE(search, templ)
    kw = dict(step=jnp.float32(1.25), penalty=jnp.float32(1.0))
    best = np.log(float(SCALE_CHANGE(search, templ, resp, **kw))) / np.log(1.25)
    fit = np.log(float(SCALE_CHANGE(search, templ, resp, fit="parabola", **kw)))
    fit /= np.log(1.25)
    assert min(0.0, np.sign(between)) < fit < max(0.0, np.sign(between))
    assert round(best, 5) in (0.0, np.sign(between))
    assert abs(fit - between) < abs(best - between)


def test_parabola_offset():
    """The vertex of a downward parabola, clipped to [-1, 1]; the better end where it opens
    upward (or is a line)."""
    x = np.array([-1.0, 0.0, 1.0])
    for vertex in (-0.3, 0.0, 0.45):
        np.testing.assert_allclose(correlation.parabola_offset(jnp.asarray(2 - (x - vertex)**2)),
                                   vertex, atol=1e-6)
    assert float(correlation.parabola_offset(jnp.asarray(2 - (x - 3.0)**2))) == 1.0
    assert float(correlation.parabola_offset(jnp.asarray(1 + (x - 0.2)**2))) == -1.0
    assert float(correlation.parabola_offset(jnp.asarray([1.0, 2.0, 3.0]))) == 1.0


@pytest.mark.parametrize("fit", correlation.SCALE_FITS)
def test_five_scales_reach_two_steps(fit):
    """Five sizes try ``step ** -2 .. step ** 2``: a target grown two steps is found, where
    three sizes stop at one step; the parabola reads the tried size itself."""
    templ = correlation.template(_blobs(4))
    search = _blobs(4, 1.15**2)
    resp = RESPONSE(search, templ)
    kw = dict(step=jnp.float32(1.15), penalty=jnp.float32(0.99), fit=fit)
    five = float(SCALE_CHANGE(search, templ, resp, scales=5, **kw))
    assert five == pytest.approx(1.15**2, rel=0.01)
    assert float(SCALE_CHANGE(search, templ, resp, **kw)) == pytest.approx(1.15)
    np.testing.assert_allclose(correlation.tried_changes(jnp.float32(1.15), 5),
                               1.15 ** np.arange(-2.0, 3.0), rtol=1e-6)


def test_odd_shapes_are_refused():
    with pytest.raises(ValueError, match="not multiples of 4"):
        correlation.template(np.zeros((10, 12, 3), np.float32))
    with pytest.raises(ValueError, match="not even"):
        correlation.response(np.zeros((12, 12, 3), np.float32), np.zeros((5, 6, 3), np.float32))
    m = np.zeros((12, 12, 3), np.float32)
    with pytest.raises(ValueError, match="not odd"):
        correlation.scale_change(m, m[3:9, 3:9], np.zeros((13, 13)), step=1.1, penalty=1.0,
                                 scales=4)
    with pytest.raises(ValueError, match="not one of"):
        correlation.scale_change(m, m[3:9, 3:9], np.zeros((13, 13)), step=1.1, penalty=1.0,
                                 fit="mean")


def test_box_template():
    """At the window's center half it is the template; elsewhere the bilinear resampling of
    the cells under the box (checked against cv2 on a box one cell right and two cells high)."""
    import cv2

    feats = jnp.asarray(np.random.default_rng(3).normal(size=(12, 12, 5)), jnp.float32)
    center = jnp.asarray([0.25, 0.25, 0.75, 0.75])
    np.testing.assert_array_equal(correlation.box_template(feats, center, (6, 6)),
                                  correlation.template(feats))
    # cells 4..9 across (x), rows 2..9 down (y) resampled to 6 x 6
    rect = jnp.asarray([4 / 12, 2 / 12, 10 / 12, 10 / 12])
    got = np.asarray(correlation.box_template(feats, rect, (6, 6)))
    x = np.arange(6, dtype=np.float32) + 4
    y = (np.arange(6, dtype=np.float32) + 0.5) * 8 / 6 - 0.5 + 2
    mx, my = np.meshgrid(x, y)
    want = np.stack([cv2.remap(np.asarray(feats[..., c]), mx, my, cv2.INTER_LINEAR)
                     for c in range(5)], axis=-1)
    np.testing.assert_allclose(got, want, atol=1e-4)
