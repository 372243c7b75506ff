"""The Siamese head: the untrained head is the correlation localizer, its response (and the
shipped head's) peaks at a known shift of a real feature map, the fused map's response against
numpy, SiamFC's labels and logistic loss against numpy, and the shipped weights are the
recorded file."""
import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.networks import correlation, efficientnet, siamese
from jvtrack.networks import weights as weight_files
from jvtrack.trackers import concept


def _texture(seed, h=240, w=320):
    """A smooth random RGB image (H, W, 3) uint8: structure at several scales everywhere."""
    rng = np.random.default_rng(seed)
    img = sum(cv2.resize(rng.normal(size=(h // s, w // s, 3)).astype(np.float32), (w, h),
                         interpolation=cv2.INTER_CUBIC) for s in (4, 8, 16))
    img = (img - img.min()) / (img.max() - img.min()) * 255
    return img.astype(np.uint8)


@pytest.fixture(scope="module")
def shifted_pair(backbone):
    """Stride-16 maps of an exemplar window and of a search window moved 3 cells right and 3
    cells up (a quarter window each way), so the target sits 3 cells left of and below the
    search window's center: response element (6 + 3, 6 - 3) of the 13 x 13."""
    frame = _texture(0)
    box = jnp.asarray([120.0, 90.0, 64.0, 64.0])
    config = concept.DEFAULT
    wbox = concept.window_box(box, config)
    moved = wbox + jnp.asarray([32.0, -32.0, 0.0, 0.0])  # a quarter of the 128 px window
    hw = jnp.asarray(frame.shape[:2])
    # jitted: op by op, every layer of the backbone would compile on its own
    crops = jax.jit(lambda b: concept.window_crops(frame, b, hw, config)[0])
    windows = jnp.stack([crops(wbox), crops(moved)])
    _, mid = jax.jit(efficientnet.features_and_mid)(backbone, windows)
    return mid[0], mid[1], (9, 3)


def test_untrained_head_is_the_correlation(shifted_pair):
    exemplar, search, _ = shifted_pair
    params = siamese.init(jax.random.key(0))
    got = siamese.response(params, search, exemplar)
    want = correlation.response(search, correlation.template(exemplar))
    np.testing.assert_allclose(got, want, atol=1e-5)


@pytest.mark.parametrize("which", ["untrained", "shipped"])
def test_response_peaks_at_the_shift(shifted_pair, which):
    exemplar, search, peak = shifted_pair
    params = (siamese.init(jax.random.key(0)) if which == "untrained"
              else concept.load_weights().siamese)
    resp = np.asarray(jax.jit(siamese.response)(params, search, exemplar))
    assert resp.shape == (13, 13)
    assert np.unravel_index(resp.argmax(), resp.shape) == peak
    # and not at the center, where an unmoved target would be
    assert resp[peak] > resp[6, 6] + 0.1


def test_fused_response_adds_the_two_products(shifted_pair, ncc_parts):
    """The fused localizer's response: the untrained and the shipped head's products added
    under one norm (numpy, patch by patch); with the untrained head it is the correlation's."""
    exemplar, search, peak = shifted_pair
    head = concept.load_weights().siamese
    got = np.asarray(correlation.response(siamese.fused(head, search),
                                          correlation.template(siamese.fused(head, exemplar))))
    p1, e1, t1 = ncc_parts(search, correlation.template(exemplar))
    p2, e2, t2 = ncc_parts(siamese.adjust(head, search),
                           correlation.template(siamese.adjust(head, exemplar)))
    want = (p1 + p2) / np.sqrt((e1 + e2) * (t1 + t2))
    np.testing.assert_allclose(got, want, atol=1e-4)
    assert np.unravel_index(got.argmax(), got.shape) == peak
    # neither part alone
    assert not np.allclose(got, p1 / np.sqrt(e1 * t1), atol=1e-2)
    assert not np.allclose(got, p2 / np.sqrt(e2 * t2), atol=1e-2)
    untrained = siamese.init(jax.random.key(0))
    np.testing.assert_allclose(
        correlation.response(siamese.fused(untrained, search),
                             correlation.template(siamese.fused(untrained, exemplar))),
        correlation.response(search, correlation.template(exemplar)), atol=1e-5)


def test_adjust_residual_branch():
    """adjust = x W + b + relu(x U + c) V, per cell, against numpy."""
    rng = np.random.default_rng(0)
    params = jax.tree.map(lambda a: jnp.asarray(rng.normal(size=np.shape(a)), jnp.float32),
                          siamese.init(jax.random.key(0)))
    x = rng.normal(size=(3, 5, siamese.CHANNELS)).astype(np.float32)
    p = {k: np.asarray(v, np.float64) for k, v in params.items()}
    want = x @ p["W"] + p["b"] + np.maximum(x @ p["U"] + p["c"], 0) @ p["V"]
    np.testing.assert_allclose(siamese.adjust(params, x), want, rtol=1e-4, atol=1e-3)
    with pytest.raises(ValueError, match="112 channels"):
        siamese.adjust(params, x[..., :100])


def test_labels_and_loss_match_numpy():
    rng = np.random.default_rng(1)
    resp = rng.uniform(-1, 1, (13, 11)).astype(np.float32)
    center = np.asarray([0.3, 0.62], np.float32)
    params = dict(siamese.init(jax.random.key(0)), gain=jnp.asarray(4.0), bias=jnp.asarray(-1.0))
    ii, jj = np.mgrid[0:13, 0:11]
    pos = (jj / 10 - 0.3) ** 2 + (ii / 12 - 0.62) ** 2 <= siamese.POSITIVE_RADIUS ** 2
    np.testing.assert_array_equal(siamese.labels(jnp.asarray(center), resp.shape), pos)
    assert 0 < pos.sum() < pos.size
    z = 4.0 * resp.astype(np.float64) - 1.0
    want = 0.5 * np.log1p(np.exp(-z[pos])).mean() + 0.5 * np.log1p(np.exp(z[~pos])).mean()
    got = siamese.logistic_loss(params, jnp.asarray(resp), jnp.asarray(center))
    np.testing.assert_allclose(got, want, rtol=1e-5)
    # a center outside the map: negatives only
    far = jnp.asarray([3.0, 3.0])
    np.testing.assert_allclose(siamese.logistic_loss(params, jnp.asarray(resp), far),
                               np.log1p(np.exp(z)).mean(), rtol=1e-5)


def test_shipped_weights_are_the_recorded_file(tmp_path):
    assert weight_files.sha256(concept.SIAMESE_FILE) == concept.SIAMESE_SHA256
    assert concept.SIAMESE_FILE.stat().st_size <= 10 * 2**20
    # a changed file is refused when it is the shipped one
    changed = tmp_path / "siamese.npz"
    params = concept.load_weights().siamese
    weight_files.save_tree(changed, dict(params, bias=params["bias"] + 1.0))
    with pytest.raises(weight_files.WeightsError, match="sha256"):
        weight_files.check_sha256(changed, concept.SIAMESE_SHA256)
