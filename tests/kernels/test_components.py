import cv2
import jax
import numpy as np
import pytest

from jvtrack.kernels import components

SHAPE = (24, 32)
label = jax.jit(components.connected_components, static_argnames="connectivity")


def _same_partition(a, b):
    """Labels a and b (0 = background) describe the same partition of the foreground."""
    if not np.array_equal(a > 0, b > 0):
        return False
    pairs = np.unique(np.stack([a[a > 0], b[b > 0]]), axis=1)
    return len(np.unique(pairs[0])) == pairs.shape[1] == len(np.unique(pairs[1]))


def _rings(h, w):
    """Nested one-pixel-wide open rings (long thin corridors): slow for label propagation."""
    m = np.zeros((h, w), bool)
    top, left, bottom, right = 0, 0, h - 1, w - 1
    while top <= bottom and left <= right:
        m[top, left : right + 1] = True
        m[top : bottom + 1, right] = True
        if bottom - top >= 2:
            m[bottom, left : right + 1] = True
        if right - left >= 2 and bottom - top >= 4:
            m[top + 2 : bottom + 1, left] = True
        top, left, bottom, right = top + 2, left + 2, bottom - 2, right - 2
    return m


@pytest.mark.parametrize("connectivity", [4, 8])
@pytest.mark.parametrize("seed", [0, 1])
def test_partition_matches_cv2(seed, connectivity):
    m = np.random.default_rng(seed).random(SHAPE) < 0.45
    _, ref = cv2.connectedComponents(m.astype(np.uint8), connectivity=connectivity)
    got = np.asarray(label(m, connectivity=connectivity))
    assert got.dtype == np.int32
    assert _same_partition(got, ref)
    # each label is 1 + the smallest flat index of its component
    for lab in np.unique(got[got > 0]):
        assert np.flatnonzero(got.ravel() == lab)[0] + 1 == lab


def test_rings_full_and_empty():
    for m in [_rings(*SHAPE), np.ones(SHAPE, bool), np.zeros(SHAPE, bool)]:
        _, ref = cv2.connectedComponents(m.astype(np.uint8), connectivity=8)
        assert _same_partition(np.asarray(label(m, connectivity=8)), ref)


def test_eager_vmap_sizes():
    ms = np.random.default_rng(3).random((2,) + SHAPE) < 0.5
    jitted = np.stack([np.asarray(label(m, connectivity=8)) for m in ms])
    np.testing.assert_array_equal(np.asarray(components.connected_components(ms[0])), jitted[0])
    vm = jax.jit(jax.vmap(components.connected_components))(ms)
    np.testing.assert_array_equal(np.asarray(vm), jitted)
    sizes = np.asarray(components.component_sizes(jitted[0]))
    np.testing.assert_array_equal(sizes, np.bincount(jitted[0].ravel(), minlength=ms[0].size + 1))


def test_bad_input():
    with pytest.raises(ValueError, match="connectivity"):
        components.connected_components(np.zeros(SHAPE, bool), connectivity=6)
    with pytest.raises(ValueError, match="mask"):
        components.connected_components(np.zeros((2, 2, 2), bool))
