"""The LED centers of ``pipeline.window_blobs`` against analytic spots at fractional offsets.

A spot is an anisotropic Gaussian ``A exp(-d^T S^-1 d / 2)`` over a dim background, each
pixel the mean of 8 x 8 samples of its area (pixel (x, y) covers [x - 0.5, x + 0.5)), clipped
at 255 (a saturated core when A > 255). The true center is the Gaussian's; the bound is
stated per case below, and the chapter's plain weights (w_j = v, ``center_floor`` 0) must miss
it on the round, elongated and near-edge spots (a saturated core has steep sides, so the
plateau there moves the center less).
"""
import jax
import numpy as np
import pytest

from jvtrack.stereo import pipeline

S = 48
CFG = pipeline.PipelineConfig()
FRACTIONS = np.linspace(0.0, 0.8, 5)


def spot(center, *, amplitude, sigma, angle=0.0, background=20.0, size=S):
    """(size, size, 3) float32 window: a green spot (R = 0.2 A, G = A, B = 0.3 A)."""
    sub = (np.arange(8) + 0.5) / 8 - 0.5
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64)
    x = xx[..., None, None] + sub[None, None, None, :] - center[0]
    y = yy[..., None, None] + sub[None, None, :, None] - center[1]
    c, s = np.cos(angle), np.sin(angle)
    u, v = c * x + s * y, -s * x + c * y
    g = np.exp(-0.5 * ((u / sigma[0]) ** 2 + (v / sigma[1]) ** 2)).mean(axis=(-1, -2))
    rgb = background + amplitude * g[..., None] * np.array([0.2, 1.0, 0.3])
    return np.clip(rgb, 0.0, 255.0).astype(np.float32)


CASES = {  # name: (spot options, base center (x, y) px, bound on the center error px)
    # measured maxima with the defaults (center_floor 70 DN): 0.054, 0.029, 0.036, 0.022 px;
    # with center_floor 0 (w_j = v): 0.092, 0.020, 0.093, 0.069 px (python the loop of
    # _errors over CASES with pipeline.default_params(center_floor=...))
    "round": (dict(amplitude=230.0, sigma=(1.6, 1.6)), (20.0, 25.0), 0.06),
    "saturated": (dict(amplitude=900.0, sigma=(1.8, 1.8)), (23.0, 21.0), 0.035),
    "elongated": (dict(amplitude=500.0, sigma=(2.8, 1.2), angle=0.5), (22.0, 24.0), 0.04),
    "near the edge": (dict(amplitude=600.0, sigma=(1.5, 1.5)), (8.0, 39.0), 0.025),
}

DETECT = jax.jit(pipeline.window_blobs, static_argnames="config")


def _errors(options, base, params):
    errs = []
    for fx in FRACTIONS:
        for fy in FRACTIONS:
            true = np.array([base[0] + fx, base[1] + fy])
            b = DETECT(spot(true, **options), config=CFG, params=params)
            assert bool(b.valid[0]) and not bool(b.valid[1:].any())
            assert int(b.color[0]) == 1
            errs.append(np.linalg.norm(np.asarray(b.center[0]) - true))
    return np.array(errs)


@pytest.mark.parametrize("name", list(CASES))
def test_center_within_bound(name):
    options, base, bound = CASES[name]
    err = _errors(options, base, pipeline.default_params())
    assert err.max() < bound, (name, err.max())


@pytest.mark.parametrize("name", ["round", "elongated", "near the edge"])
def test_plain_weights_miss_the_bound(name):
    # the rule: weights that fall to 0 at the blob's edge; w_j = v (a plateau under the whole
    # blob) is pulled towards the centroid of the pixel set
    options, base, bound = CASES[name]
    err = _errors(options, base, pipeline.default_params(center_floor=0.0))
    assert err.max() > 1.5 * bound, (name, err.max())


def test_window_blobs_jit_equals_eager():
    crop = spot((20.3, 25.6), amplitude=400.0, sigma=(1.7, 1.4))
    params = pipeline.default_params()
    a = pipeline.window_blobs(crop, config=CFG, params=params)
    b = DETECT(crop, config=CFG, params=params)
    np.testing.assert_allclose(np.asarray(a.center), np.asarray(b.center), atol=1e-5)
    np.testing.assert_array_equal(np.asarray(a.valid), np.asarray(b.valid))
