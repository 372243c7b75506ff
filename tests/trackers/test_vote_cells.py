import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.trackers.vote import cells


def _recursive_reference(t, b, *, base, depth, theta_u, min_count):
    """The dissertation's divide and conquer (5.2) written as a plain recursion in numpy.

    Returns (F,) slot of each fine bin, (F,) uniqueness of that cell, and the set of leaf slots.
    """
    g_fine = base * 2**depth
    t3 = t.reshape(g_fine, g_fine, g_fine)
    b3 = b.reshape(g_fine, g_fine, g_fine)
    offsets = cells.level_offsets(base=base, depth=depth)
    cell = np.full((g_fine,) * 3, -1, np.int64)
    uniq = np.zeros((g_fine,) * 3)
    leaves = set()

    def visit(level, i, j, k, parent_d):
        r = 2 ** (depth - level)
        sl = np.s_[i * r : (i + 1) * r, j * r : (j + 1) * r, k * r : (k + 1) * r]
        nt, nb = t3[sl].sum(), b3[sl].sum()
        n = nt + nb
        d = (nt - nb) / n if n > 0 else parent_d
        if level < depth and d <= theta_u and n > min_count:
            for di in range(2):
                for dj in range(2):
                    for dk in range(2):
                        visit(level + 1, 2 * i + di, 2 * j + dj, 2 * k + dk, d)
            return
        g = base * 2**level
        slot = offsets[level] + (i * g + j) * g + k
        cell[sl] = slot
        uniq[sl] = d
        leaves.add(slot)

    for i in range(base):
        for j in range(base):
            for k in range(base):
                visit(0, i, j, k, 0.0)
    return cell.reshape(-1), uniq.reshape(-1), leaves


def _counts(seed, base, depth):
    """Clustered sparse counts: target and background blobs that overlap in part."""
    rng = np.random.default_rng(seed)
    g = base * 2**depth
    pts_t = np.clip(rng.normal([0.3, 0.6, 0.5], 0.12, (300, 3)), 0, 0.999)
    pts_b = np.clip(rng.normal([0.45, 0.5, 0.5], 0.2, (900, 3)), 0, 0.999)
    idx = lambda p: np.ravel_multi_index(tuple((p * g).astype(int).T), (g, g, g))
    return (
        np.bincount(idx(pts_t), minlength=g**3).astype(np.float32),
        np.bincount(idx(pts_b), minlength=g**3).astype(np.float32),
    )


BUILD = jax.jit(cells.build_cells, static_argnames=("base", "depth"))


@pytest.mark.parametrize("base,depth,min_count", [(4, 2, 3.0), (3, 1, 0.0), (4, 0, 1.0)])
def test_build_cells_matches_recursion(base, depth, min_count):
    t, b = _counts(base + depth, base, depth)
    ref_cell, ref_d, ref_leaves = _recursive_reference(
        t, b, base=base, depth=depth, theta_u=0.05, min_count=min_count
    )
    table = BUILD(t, b, base=base, depth=depth, theta_u=0.05, min_count=min_count)
    np.testing.assert_array_equal(np.asarray(table.cell_of_bin), ref_cell)
    np.testing.assert_allclose(np.asarray(cells.bin_uniqueness(table)), ref_d, atol=1e-6)
    assert set(np.flatnonzero(np.asarray(table.leaf)).tolist()) == ref_leaves
    if depth > 0:  # the splits happened: several levels are used
        levels = np.searchsorted(
            cells.level_offsets(base=base, depth=depth), ref_cell, side="right"
        )
        assert len(np.unique(levels)) > 1


def test_leaves_partition_the_space():
    t, b = _counts(7, 4, 2)
    table = BUILD(t, b, base=4, depth=2, theta_u=0.05, min_count=3.0)
    leaf = np.asarray(table.leaf)
    # every fine bin maps to a leaf, and the leaves' target counts add up to all descriptors
    assert leaf[np.asarray(table.cell_of_bin)].all()
    np.testing.assert_allclose(np.asarray(table.target)[leaf].sum(), t.sum(), rtol=1e-6)


def test_pool_levels_and_uniqueness():
    x = np.arange(8**3, dtype=np.float32)
    pooled = np.asarray(cells.pool_levels(x, base=2, depth=2))
    assert pooled.shape == (8 + 64 + 512,)
    np.testing.assert_allclose(pooled[:8].sum(), x.sum())
    np.testing.assert_allclose(pooled[0], x.reshape(8, 8, 8)[:4, :4, :4].sum())
    np.testing.assert_allclose(pooled[72:], x)
    d = np.asarray(cells.uniqueness(jnp.array([3.0, 0.0, 1.0]), jnp.array([1.0, 0.0, 3.0])))
    np.testing.assert_allclose(d, [0.5, 0.0, -0.5])


def test_jit_equals_eager_and_vmap_equals_loop():
    pairs = [_counts(s, 3, 1) for s in range(3)]
    eager = [
        cells.build_cells(t, b, base=3, depth=1, theta_u=0.05, min_count=2.0) for t, b in pairs
    ]
    ts = np.stack([p[0] for p in pairs])
    bs = np.stack([p[1] for p in pairs])
    thetas = jnp.array([0.05, 0.05, 0.05])
    batched = jax.vmap(functools.partial(BUILD, base=3, depth=1, min_count=2.0))(
        ts, bs, theta_u=thetas
    )
    for i, e in enumerate(eager):
        j = BUILD(*pairs[i], base=3, depth=1, theta_u=0.05, min_count=2.0)
        for a, c, v in zip(e, j, batched):
            np.testing.assert_allclose(np.asarray(a), np.asarray(c), atol=1e-6)
            np.testing.assert_allclose(np.asarray(a), np.asarray(v)[i], atol=1e-6)


def test_bad_shape_is_rejected():
    with pytest.raises(ValueError, match="fine_counts must be"):
        cells.pool_levels(np.zeros(10), base=2, depth=1)
