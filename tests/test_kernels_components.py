import cv2
import jax
import numpy as np
import pytest

from jvtrack.kernels import components


def _same_partition(a, b):
    """Labels a and b (0 = background) describe the same partition of the foreground."""
    if not np.array_equal(a > 0, b > 0):
        return False
    pairs = np.unique(np.stack([a[a > 0], b[b > 0]]), axis=1)
    return len(np.unique(pairs[0])) == pairs.shape[1] == len(np.unique(pairs[1]))


def _spiral(n):
    m = np.zeros((n, n), bool)
    y, x, d = 0, 0, 0
    dirs = [(0, 1), (1, 0), (0, -1), (-1, 0)]
    lo, hi = [0, 0], [n - 1, n - 1]
    for k in range(0, n, 2):
        m[k, k:n - k] = True
        m[k:n - k, n - 1 - k] = True
        m[n - 1 - k, k:n - k] = True
        if k + 2 < n - k:
            m[k + 2:n - k, k] = True
    return m


@pytest.mark.parametrize("connectivity", [4, 8])
@pytest.mark.parametrize("seed", [0, 1])
def test_partition_matches_cv2(seed, connectivity):
    m = np.random.default_rng(seed).random((31, 43)) < 0.45
    _, ref = cv2.connectedComponents(m.astype(np.uint8), connectivity=connectivity)
    got = np.asarray(components.connected_components(m, connectivity=connectivity))
    assert got.dtype == np.int32
    assert _same_partition(got, ref)
    # each label is 1 + the smallest flat index of its component
    for lab in np.unique(got[got > 0]):
        assert np.flatnonzero(got.ravel() == lab)[0] + 1 == lab


def test_snake_and_empty():
    m = _spiral(21)
    _, ref = cv2.connectedComponents(m.astype(np.uint8), connectivity=8)
    assert _same_partition(np.asarray(components.connected_components(m)), ref)
    assert not np.asarray(components.connected_components(np.zeros((5, 6), bool))).any()


def test_sizes_jit_vmap():
    ms = np.random.default_rng(3).random((3, 12, 14)) < 0.5
    f = components.connected_components
    loop = np.stack([np.asarray(f(m)) for m in ms])
    np.testing.assert_array_equal(np.asarray(jax.vmap(f)(ms)), loop)
    np.testing.assert_array_equal(np.asarray(jax.jit(f)(ms[0])), loop[0])
    sizes = np.asarray(components.component_sizes(loop[0]))
    np.testing.assert_array_equal(sizes, np.bincount(loop[0].ravel(), minlength=12 * 14 + 1))
