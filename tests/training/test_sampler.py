"""The training windows' distribution (6.6): Laplace parameters recovered from many samples."""
import jax
import numpy as np

from jvtrack.kernels import boxes
from jvtrack.training import sampler


def _truncated_mean_abs(b, c):
    """E|x| of Laplace(0, b) conditioned on |x| < c."""
    e = np.exp(-c / b)
    return b - c * e / (1 - e)


def _fit_b(mean_abs, c):
    """The b whose truncated Laplace has this mean |x| (bisection; the map is increasing)."""
    lo, hi = 1e-4, 10.0
    for _ in range(100):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _truncated_mean_abs(mid, c) < mean_abs else (lo, mid)
    return (lo + hi) / 2


def test_laplace_parameters_recovered():
    motions = jax.jit(jax.vmap(sampler.sample_motion))(jax.random.split(jax.random.key(0), 40_000))
    shift, scale = np.asarray(motions.shift), np.asarray(motions.scale) - 1
    assert np.abs(scale).max() < sampler.MAX_SCALE_CHANGE
    assert np.abs(shift).max() < sampler.MAX_SHIFT
    for x, b, c in ((shift, sampler.B_SHIFT, sampler.MAX_SHIFT),
                    (scale, sampler.B_SCALE, sampler.MAX_SCALE_CHANGE)):
        assert abs(np.median(x)) < 0.01 * b  # centered: u = 0
        for axis in range(2):
            assert abs(_fit_b(np.abs(x[:, axis]).mean(), c) - b) < 0.03 * b
        # the shape is Laplace: the magnitude's histogram against the truncated density
        mag = np.abs(x).ravel()
        edges = np.linspace(0, c, 9)
        counts, _ = np.histogram(mag, edges)
        expected = np.diff(-np.exp(-edges / b)) / (1 - np.exp(-c / b)) * mag.size
        np.testing.assert_allclose(counts, expected, rtol=0.1, atol=30)
    assert abs(np.corrcoef(shift[:, 0], shift[:, 1])[0, 1]) < 0.03  # independent axes


def test_moved_box_and_window():
    box = np.asarray([10.0, 20.0, 40.0, 30.0], np.float32)
    m = sampler.Motion(np.asarray([0.5, -0.25], np.float32), np.asarray([1.2, 0.8], np.float32))
    moved = sampler.moved_box(box, m)
    np.testing.assert_allclose(boxes.center(moved), np.asarray(boxes.center(box)) + [20.0, -7.5],
                               atol=1e-5)
    np.testing.assert_allclose(moved[2:], [48.0, 24.0], atol=1e-5)
    # the target's center is inside the window twice the moved box for every allowed motion
    keys = jax.random.split(jax.random.key(1), 2000)
    moved = jax.vmap(lambda k: sampler.moved_box(box, sampler.sample_motion(k)))(keys)
    windows = jax.vmap(lambda b: boxes.scale(b, 2.0))(moved)
    c = boxes.center(box)
    lo, hi = windows[:, :2] - 0.5, windows[:, :2] + windows[:, 2:] - 0.5
    assert bool(((c >= lo) & (c <= hi)).all())


def test_frame_pairs():
    rng = np.random.default_rng(0)
    t, s = sampler.frame_pairs(rng, 50, per_frame=4, max_gap=10, static_fraction=0.25)
    assert t.shape == s.shape == (200,)
    np.testing.assert_array_equal(np.bincount(t), np.full(50, 4))
    gap = np.abs(s - t)
    assert gap.max() <= 10 and s.min() >= 0 and s.max() < 50
    assert 0.15 < np.mean(gap == 0) < 0.35  # the static (single-frame) samples
    t1, s1 = sampler.frame_pairs(np.random.default_rng(0), 1, per_frame=3, max_gap=10,
                                 static_fraction=0.0)
    np.testing.assert_array_equal(s1, t1)
