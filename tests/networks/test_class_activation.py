"""Heat maps and the target concept (6.2-6.5) against a numpy reference."""
import jax
import numpy as np

from jvtrack.networks import class_activation


def _np_coverage(rect, shape, sub=64):
    """Cell coverage by supersampling each cell with sub x sub points."""
    h, w = shape
    ys = (np.arange(h * sub) + 0.5) / (h * sub)
    xs = (np.arange(w * sub) + 0.5) / (w * sub)
    inside = ((ys >= rect[1]) & (ys < rect[3]))[:, None] & ((xs >= rect[0]) & (xs < rect[2]))[None]
    return inside.reshape(h, sub, w, sub).mean(axis=(1, 3))


def _np_concept(feats, class_weights, rect, sub=400):
    maps = np.maximum(np.einsum("hwc,nc->nhw", feats, class_weights), 0)  # (6.3), rectified
    cover = _np_coverage(rect, maps.shape[1:], sub)
    inside = (maps * cover).sum(axis=(1, 2))
    outside = (maps * (1 - cover)).sum(axis=(1, 2))
    s = (inside - outside) / (inside + outside)  # (6.4)
    a = (s + 0.5) * 2 / 3  # (6.5)
    return (a[:, None] * class_weights).sum(0) / np.abs(a).sum(), a


def test_coverage_matches_supersampling():
    for rect in ([0.25, 0.25, 0.75, 0.75], [0.1, 0.33, 0.52, 0.9], [-0.2, 0.5, 0.4, 1.3]):
        np.testing.assert_allclose(class_activation.coverage(np.asarray(rect, np.float32), (6, 7)),
                                   _np_coverage(rect, (6, 7), sub=240), atol=5e-3)


def test_heat_map_and_concept_match_numpy():
    rng = np.random.default_rng(0)
    feats = np.maximum(rng.normal(size=(6, 6, 32)), 0).astype(np.float32)
    feats[2:4, 1:3] += 2.0 * rng.random(32).astype(np.float32)  # a "target" pattern
    weights = rng.normal(size=(7, 32)).astype(np.float32)
    rect = np.asarray([0.15, 0.3, 0.55, 0.7], np.float32)
    np.testing.assert_allclose(class_activation.heat_map(feats, weights[0]),
                               np.maximum(feats @ weights[0], 0), rtol=1e-5, atol=1e-5)
    concept, a = jax.jit(class_activation.target_concept)(feats, weights, rect)
    want_concept, want_a = _np_concept(feats, weights, rect)
    np.testing.assert_allclose(a, want_a, atol=1e-3)  # supersampled coverage: ~1e-3
    np.testing.assert_allclose(concept, want_concept, atol=2e-3)
    assert a.min() < 0 < a.max()  # both kinds of classes in the fixture


def test_scores_of_the_text():
    """(6.4) and (6.5): a uniform map in a window twice the box scores -0.5, rescaled 0; a map
    all inside the box scores 1, rescaled 1; all outside -1, rescaled -1/3."""
    centered = np.asarray([0.25, 0.25, 0.75, 0.75], np.float32)
    cover = class_activation.coverage(centered, (8, 8))
    uniform = np.ones((8, 8), np.float32)
    inside = np.asarray(cover == 1, np.float32)
    outside = 1 - np.asarray(cover > 0, np.float32)
    score = class_activation.inside_score
    assert np.isclose(score(uniform, cover), -0.5, atol=1e-5)
    assert np.isclose(class_activation.rescale(score(uniform, cover)), 0.0, atol=1e-5)
    assert np.isclose(class_activation.rescale(score(inside, cover)), 1.0, atol=1e-5)
    assert np.isclose(class_activation.rescale(score(outside, cover)), -1 / 3, atol=1e-5)
    feats = np.ones((8, 8, 3), np.float32)
    quality = class_activation.quality(feats, np.ones(3, np.float32), centered)
    assert np.isclose(quality, 0.0, atol=1e-5)


def test_top_classes():
    logits = np.asarray([0.1, 3.0, -1.0, 2.0, 5.0], np.float32)
    np.testing.assert_array_equal(class_activation.top_classes(logits, 3), [4, 1, 3])


def test_mass_center():
    """The heat map's center of mass in window fractions, against a numpy reference (cell
    centers at (j + 0.5) / n); a map that is all zero gives the window's center."""
    rng = np.random.default_rng(3)
    heat = rng.random((6, 8)).astype(np.float32) ** 4
    vs, us = np.meshgrid((np.arange(6) + 0.5) / 6, (np.arange(8) + 0.5) / 8, indexing="ij")
    want = [(heat * us).sum() / heat.sum(), (heat * vs).sum() / heat.sum()]
    np.testing.assert_allclose(jax.jit(class_activation.mass_center)(heat), want, atol=1e-5)
    one = np.zeros((6, 6), np.float32)
    one[1, 4] = 2.0
    np.testing.assert_allclose(class_activation.mass_center(one), [4.5 / 6, 1.5 / 6], atol=1e-5)
    zero = np.zeros((6, 6), np.float32)
    np.testing.assert_allclose(class_activation.mass_center(zero), [0.5, 0.5])
