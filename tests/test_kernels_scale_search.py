import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import scale_search as ss

SCALES = (0.9, 0.95, 1.0, 1.05, 1.1)


def _brute_force(conf, prev_center, prev_size, centers, scales, mean, std, temperature, cost):
    """Every candidate box summed pixel by pixel (centers in [c - s/2, c + s/2))."""
    h, w = conf.shape
    ys, xs = np.mgrid[0:h, 0:w]
    best = (-np.inf, None)
    for m, (cx, cy) in enumerate(centers):
        for sx, sy in itertools.product(scales, scales):
            bw, bh = prev_size[0] * sx, prev_size[1] * sy
            inside = (xs >= cx - bw / 2) & (xs < cx + bw / 2) & (ys >= cy - bh / 2) & (ys < cy + bh / 2)
            lik = conf[inside].sum()
            z = (np.array([cx - prev_center[0], cy - prev_center[1], sx - 1, sy - 1]) - mean) / std
            post = (lik - cost[0] * bw - cost[1] * bh) / temperature - 0.5 * np.sum(z**2)
            if post > best[0]:
                best = (post, (cx, cy, bw, bh, sx, sy, lik))
    return best


@pytest.fixture(scope="module")
def problem():
    rng = np.random.default_rng(0)
    h, w = 30, 41
    ys, xs = np.mgrid[0:h, 0:w]
    # a target blob of 12 x 8 px at (23, 13) on a slightly negative background, plus noise
    conf = np.where((np.abs(xs - 23) < 6) & (np.abs(ys - 13) < 4), 1.0, -0.2)
    conf = (conf + 0.1 * rng.standard_normal((h, w))).astype(np.float32)
    grid = np.stack(np.meshgrid(np.arange(-4, 5, 2), np.arange(-4, 5, 2), indexing="xy"), -1)
    centers = (np.array([21.0, 12.0]) + grid.reshape(-1, 2)).astype(np.float32)
    return conf, np.array([21.0, 12.0], np.float32), np.array([11.0, 9.0], np.float32), centers


SEARCH = jax.jit(functools.partial(ss.map_search, scales=SCALES))


@pytest.mark.parametrize("mean,std,temp,cost", [((0, 0, 0, 0), (3, 3, 0.1, 0.1), 1.0, (0.0, 0.0)),
                                                ((1, -1, 0.05, 0), (1, 2, 0.03, 0.2), 5.0, (0.3, -0.2))])
def test_map_search_matches_brute_force(problem, mean, std, temp, cost):
    conf, c0, s0, centers = problem
    mean, std = np.array(mean, np.float32), np.array(std, np.float32)
    post, (cx, cy, bw, bh, sx, sy, lik) = _brute_force(conf, c0, s0, centers, SCALES, mean, std, temp, cost)
    got = SEARCH(conf, prev_center=c0, prev_size=s0, centers=centers, motion=ss.Motion(mean, std),
                 temperature=temp, size_cost=np.array(cost, np.float32))
    np.testing.assert_allclose(np.asarray(got.center), [cx, cy])
    np.testing.assert_allclose(np.asarray(got.size), [bw, bh], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(got.scale), [sx, sy], rtol=1e-6)
    np.testing.assert_allclose(float(got.log_posterior), post, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(float(got.likelihood), lik, rtol=1e-4, atol=1e-4)
    eager = ss.map_search(conf, prev_center=c0, prev_size=s0, centers=centers, scales=SCALES,
                          motion=ss.Motion(mean, std), temperature=temp, size_cost=cost)
    np.testing.assert_allclose(np.asarray(eager.center), np.asarray(got.center))


def test_motion_model():
    hist = np.array([[0, 0, 10, 20], [1, 0, 10, 20], [2, 5, 11, 20], [4, 5, 11, 22]], np.float32)
    floor = np.array([0.5, 0.5, 0.01, 0.01], np.float32)
    got = ss.motion_model(hist, 3, floor=floor)  # rows 1..3 valid: 2 changes
    changes = np.array([[1, 5, 0.1, 0.0], [2, 0, 0.0, 0.1]])
    np.testing.assert_allclose(np.asarray(got.mean), changes.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(got.std), np.sqrt(changes.var(0) + floor**2), rtol=1e-5)
    centered = ss.motion_model(hist, 3, floor=floor, zero_mean=True)
    np.testing.assert_allclose(np.asarray(centered.mean), 0.0)
    np.testing.assert_allclose(np.asarray(centered.std), np.sqrt((changes**2).mean(0) + floor**2), rtol=1e-5)
    none = ss.motion_model(hist, 1, floor=floor)
    np.testing.assert_allclose(np.asarray(none.mean), 0.0)
    np.testing.assert_allclose(np.asarray(none.std), floor)


def test_vmap_equals_loop_and_no_retracing(problem):
    conf, c0, s0, centers = problem
    motion = ss.Motion(jnp.zeros(4), jnp.array([2.0, 2.0, 0.05, 0.05]))
    confs = np.stack([conf, conf[::-1], -conf])
    run = lambda c: SEARCH(c, prev_center=c0, prev_size=s0, centers=centers, motion=motion, temperature=2.0)
    batched = jax.vmap(run)(confs)
    for i in range(3):
        one = run(confs[i])
        for a, b in zip(one, batched):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b)[i], rtol=1e-6)
    before = SEARCH._cache_size()
    run(conf + 1.0)
    assert SEARCH._cache_size() == before


def test_bad_history_is_rejected():
    with pytest.raises(ValueError, match="history must be"):
        ss.motion_model(np.zeros((5, 3)), 2, floor=np.ones(4))
