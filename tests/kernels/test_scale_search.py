import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.kernels import scale_search as ss

SCALES = (0.9, 0.95, 1.0, 1.05, 1.1)
SURROUND = 2.0**0.5


def _in_box(shape, cx, cy, bw, bh):
    ys, xs = np.mgrid[0 : shape[0], 0 : shape[1]]
    return (xs >= cx - bw / 2) & (xs < cx + bw / 2) & (ys >= cy - bh / 2) & (ys < cy + bh / 2)


def _contrast(conf, valid, cx, cy, bw, bh, surround):
    """Mean over the valid pixels of the box less the mean over the valid pixels of the ring."""
    inner = _in_box(conf.shape, cx, cy, bw, bh) & valid
    ring = _in_box(conf.shape, cx, cy, bw * surround, bh * surround) & valid & ~inner
    mean = lambda m: conf[m].mean() if m.any() else 0.0
    return mean(inner) - mean(ring)


def _brute_force(
    conf, valid, prev_center, prev_size, centers, scales, mean, std, temperature, core
):
    best = (-np.inf, None)
    for cx, cy in centers:
        for sx, sy in itertools.product(scales, scales):
            bw, bh = prev_size[0] * sx, prev_size[1] * sy
            lik = _contrast(conf, valid, cx, cy, bw * core[0], bh * core[1], SURROUND)
            z = (np.array([cx - prev_center[0], cy - prev_center[1], sx - 1, sy - 1]) - mean) / std
            post = lik / temperature - 0.5 * np.sum(z**2)
            if post > best[0]:
                best = (post, (cx, cy, bw, bh, sx, sy, lik))
    return best


@pytest.fixture(scope="module")
def problem():
    rng = np.random.default_rng(0)
    h, w = 30, 41
    ys, xs = np.mgrid[0:h, 0:w]
    # a target blob of 11 x 7 px at (23, 13) on a slightly negative background, plus noise
    conf = np.where((np.abs(xs - 23) < 6) & (np.abs(ys - 13) < 4), 1.0, -0.2)
    conf = (conf + 0.1 * rng.standard_normal((h, w))).astype(np.float32)
    valid = (
        (xs >= 1) & (xs < 38) & (ys < 27)
    )  # the first / last columns, last rows: outside the image
    grid = np.stack(np.meshgrid(np.arange(-4, 5, 2), np.arange(-4, 5, 2), indexing="xy"), -1)
    centers = (np.array([21.0, 12.0]) + grid.reshape(-1, 2)).astype(np.float32)
    return (
        conf,
        valid,
        np.array([21.0, 12.0], np.float32),
        np.array([11.0, 9.0], np.float32),
        centers,
    )


SEARCH = jax.jit(functools.partial(ss.map_search, scales=SCALES))
CONTRAST = jax.jit(functools.partial(ss.surround_contrast, surround=SURROUND))


@pytest.mark.parametrize(
    "mean,std,temp,core",
    [
        ((0, 0, 0, 0), (3, 3, 0.1, 0.1), 0.05, (1.0, 1.0)),
        ((1, -1, 0.05, 0), (1, 2, 0.03, 0.2), 0.5, (0.8, 1.2)),
    ],
)
def test_map_search_matches_brute_force(problem, mean, std, temp, core):
    conf, valid, c0, s0, centers = problem
    mean, std = np.array(mean, np.float32), np.array(std, np.float32)
    post, (cx, cy, bw, bh, sx, sy, lik) = _brute_force(
        conf, valid, c0, s0, centers, SCALES, mean, std, temp, core
    )
    got = SEARCH(
        conf,
        valid=ss.valid_rectangle(valid),
        prev_center=c0,
        prev_size=s0,
        centers=centers,
        motion=ss.Motion(mean, std),
        temperature=temp,
        core=np.array(core, np.float32),
    )
    np.testing.assert_allclose(np.asarray(got.center), [cx, cy])
    np.testing.assert_allclose(np.asarray(got.size), [bw, bh], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(got.scale), [sx, sy], rtol=1e-6)
    np.testing.assert_allclose(float(got.log_posterior), post, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(float(got.likelihood), lik, rtol=1e-4, atol=1e-5)
    eager = ss.map_search(
        conf,
        valid=ss.valid_rectangle(valid),
        prev_center=c0,
        prev_size=s0,
        centers=centers,
        scales=SCALES,
        motion=ss.Motion(mean, std),
        temperature=temp,
        core=core,
    )
    np.testing.assert_allclose(np.asarray(eager.center), np.asarray(got.center))
    np.testing.assert_allclose(np.asarray(eager.size), np.asarray(got.size))


def test_contrast_matches_brute_force_and_ignores_invalid_pixels(problem):
    conf, valid, _, _, centers = problem
    sizes = np.array([[5.0, 4.0], [11.0, 7.0], [16.5, 9.2], [30.0, 25.0]], np.float32)
    rect = ss.valid_rectangle(valid)
    np.testing.assert_array_equal(np.asarray(rect), [1, 0, 38, 27])
    got = np.asarray(CONTRAST(conf, rect, centers, sizes))
    want = [
        [_contrast(conf, valid, cx, cy, bw, bh, SURROUND) for bw, bh in sizes] for cx, cy in centers
    ]
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    junk = np.where(valid, conf, 1e3).astype(np.float32)  # values outside the image change nothing
    np.testing.assert_allclose(
        np.asarray(CONTRAST(junk, rect, centers, sizes)), got, rtol=1e-5, atol=1e-5
    )
    np.testing.assert_array_equal(
        np.asarray(ss.valid_rectangle(np.zeros((4, 5), bool))), [0, 0, 0, 0]
    )


def test_contrast_peaks_at_the_true_size_where_the_box_sum_does_not():
    """A 24 x 14 px region of confidence 0.8 (noisy, sparse) on a background of 0 (and some
    positive clutter): the contrast is largest for the true size per axis, while the box sum
    keeps growing with the box."""
    rng = np.random.default_rng(1)
    h, w, cx, cy = 80, 96, 47.5, 39.5
    ALL = np.array([0, 0, w, h], np.int32)
    target = _in_box((h, w), cx, cy, 24, 14)
    conf = np.where(target & (rng.random((h, w)) < 0.8), 1.0, 0.0)
    conf = np.where(~target & (rng.random((h, w)) < 0.1), 0.5, conf).astype(np.float32)
    factors = np.linspace(0.6, 1.6, 26)
    for axis in (0, 1):
        sizes = np.tile(np.array([24.0, 14.0], np.float32), (len(factors), 1))
        sizes[:, axis] *= factors
        scores = np.asarray(CONTRAST(conf, ALL, np.array([[cx, cy]], np.float32), sizes))[0]
        assert abs(factors[np.argmax(scores)] - 1.0) <= 0.05, (axis, factors[np.argmax(scores)])
        sums = [conf[_in_box((h, w), cx, cy, *s)].sum() for s in sizes]
        assert factors[np.argmax(sums)] > 1.4
    # scaling the map does not move the maximum
    sizes = np.stack([24.0 * factors, 14.0 * factors], 1).astype(np.float32)
    one = np.asarray(CONTRAST(conf, ALL, np.array([[cx, cy]], np.float32), sizes))
    three = np.asarray(CONTRAST(3.0 * conf, ALL, np.array([[cx, cy]], np.float32), sizes))
    np.testing.assert_allclose(three, 3.0 * one, rtol=1e-5)


def test_map_search_follows_a_grown_target():
    """The previous box is 10 % smaller than the target per axis: with a loose prior the search
    picks the 1.1 scale; with a tight scale prior it keeps the size."""
    h, w, cx, cy = 60, 60, 29.5, 29.5
    conf = np.where(_in_box((h, w), cx, cy, 22, 22), 1.0, -0.1).astype(np.float32)
    kw = dict(
        valid=np.array([0, 0, w, h], np.int32),
        prev_center=np.array([cx, cy], np.float32),
        prev_size=np.array([20.0, 20.0], np.float32),
        centers=np.array([[cx, cy]], np.float32),
        temperature=0.05,
    )
    loose = SEARCH(conf, motion=ss.Motion(jnp.zeros(4), jnp.array([1.0, 1.0, 0.2, 0.2])), **kw)
    np.testing.assert_allclose(np.asarray(loose.scale), [1.1, 1.1], rtol=1e-6)
    tight = SEARCH(conf, motion=ss.Motion(jnp.zeros(4), jnp.array([1.0, 1.0, 0.005, 0.005])), **kw)
    np.testing.assert_allclose(np.asarray(tight.scale), [1.0, 1.0], rtol=1e-6)


def test_motion_model():
    hist = np.array([[0, 0, 10, 20], [1, 0, 10, 20], [2, 5, 11, 20], [4, 5, 11, 22]], np.float32)
    floor = np.array([0.5, 0.5, 0.01, 0.01], np.float32)
    got = ss.motion_model(hist, 3, floor=floor)  # rows 1..3 valid: 2 changes
    changes = np.array([[1, 5, 0.1, 0.0], [2, 0, 0.0, 0.1]])
    np.testing.assert_allclose(np.asarray(got.mean), changes.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(got.std), np.sqrt(changes.var(0) + floor**2), rtol=1e-5)
    centered = ss.motion_model(hist, 3, floor=floor, zero_mean=True)
    np.testing.assert_allclose(np.asarray(centered.mean), 0.0)
    np.testing.assert_allclose(
        np.asarray(centered.std), np.sqrt((changes**2).mean(0) + floor**2), rtol=1e-5
    )
    none = ss.motion_model(hist, 1, floor=floor)
    np.testing.assert_allclose(np.asarray(none.mean), 0.0)
    np.testing.assert_allclose(np.asarray(none.std), floor)


def test_vmap_equals_loop_and_no_retracing(problem):
    conf, valid, c0, s0, centers = problem
    motion = ss.Motion(jnp.zeros(4), jnp.array([2.0, 2.0, 0.05, 0.05]))
    confs = np.stack([conf, conf[::-1], -conf])
    run = lambda c: SEARCH(
        c,
        valid=ss.valid_rectangle(valid),
        prev_center=c0,
        prev_size=s0,
        centers=centers,
        motion=motion,
        temperature=0.1,
        core=jnp.ones(2),
    )
    batched = jax.vmap(run)(confs)
    for i in range(3):
        one = run(confs[i])
        for a, b in zip(one, batched):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b)[i], rtol=1e-6)
    before = SEARCH._cache_size()
    run(conf + 1.0)
    assert SEARCH._cache_size() == before


def test_bad_input_is_rejected(problem):
    conf, valid, c0, s0, centers = problem
    with pytest.raises(ValueError, match="history must be"):
        ss.motion_model(np.zeros((5, 3)), 2, floor=np.ones(4))
    with pytest.raises(ValueError, match="valid must be"):
        ss.map_search(
            conf,
            valid=valid,
            prev_center=c0,
            prev_size=s0,
            centers=centers,
            scales=SCALES,
            motion=ss.Motion(jnp.zeros(4), jnp.ones(4)),
            temperature=1.0,
        )


def test_center_log_likelihood_is_added_per_center(problem):
    """A second observation of the center adds its log-likelihood to every size of that center:
    the brute-force arg max with it, and a strong enough one moves the estimate onto its center."""
    conf, valid, c0, s0, centers = problem
    motion = ss.Motion(jnp.zeros(4), jnp.array([3.0, 3.0, 0.1, 0.1]))
    rng = np.random.default_rng(1)
    extra = rng.uniform(-3.0, 0.0, centers.shape[0]).astype(np.float32)
    run = lambda ll: SEARCH(
        conf,
        valid=ss.valid_rectangle(valid),
        prev_center=c0,
        prev_size=s0,
        centers=centers,
        motion=motion,
        temperature=0.5,
        core=jnp.ones(2),
        center_log_likelihood=ll,
    )
    got = run(extra)
    best = (-np.inf, None)
    for m, (cx, cy) in enumerate(centers):
        for sx, sy in itertools.product(SCALES, SCALES):
            lik = _contrast(conf, valid, cx, cy, s0[0] * sx, s0[1] * sy, SURROUND)
            z = np.array([cx - c0[0], cy - c0[1], sx - 1, sy - 1]) / np.asarray(motion.std)
            post = lik / 0.5 - 0.5 * np.sum(z**2) + extra[m]
            if post > best[0]:
                best = (post, (cx, cy, sx, sy))
    np.testing.assert_allclose(np.asarray(got.center), best[1][:2])
    np.testing.assert_allclose(np.asarray(got.scale), best[1][2:], rtol=1e-6)
    np.testing.assert_allclose(float(got.log_posterior), best[0], rtol=1e-4, atol=1e-4)
    far = int(np.argmax(np.hypot(*(centers - np.array([23.0, 13.0])).T)))  # far from the blob
    pulled = run(np.where(np.arange(centers.shape[0]) == far, 0.0, -1e3).astype(np.float32))
    np.testing.assert_allclose(np.asarray(pulled.center), centers[far])
    zero = run(np.zeros(centers.shape[0], np.float32))
    none = SEARCH(
        conf,
        valid=ss.valid_rectangle(valid),
        prev_center=c0,
        prev_size=s0,
        centers=centers,
        motion=motion,
        temperature=0.5,
        core=jnp.ones(2),
    )
    for a, b in zip(zero, none):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b))
    with pytest.raises(ValueError, match="center_log_likelihood must be"):
        ss.map_search(
            conf,
            valid=ss.valid_rectangle(valid),
            prev_center=c0,
            prev_size=s0,
            centers=centers,
            scales=SCALES,
            motion=motion,
            temperature=1.0,
            center_log_likelihood=np.zeros(3),
        )


def test_scale_log_likelihood_is_added_per_scale_pair(problem):
    """A second observation of the scale adds its log-likelihood to every center at that scale
    pair ``[i (s_x), j (s_y)]`` (brute force over every candidate)."""
    conf, valid, c0, s0, centers = problem
    rng = np.random.default_rng(2)
    extra = rng.uniform(-2.0, 0.0, (len(SCALES), len(SCALES))).astype(np.float32)
    motion = ss.Motion(jnp.zeros(4), jnp.array([3.0, 3.0, 0.1, 0.1]))
    got = SEARCH(conf, valid=ss.valid_rectangle(valid), prev_center=c0, prev_size=s0,
                 centers=centers, motion=motion, temperature=0.5, scale_log_likelihood=extra)
    best = (-np.inf, None)
    for cx, cy in centers:
        for (i, sx), (j, sy) in itertools.product(enumerate(SCALES), enumerate(SCALES)):
            lik = _contrast(conf, valid, cx, cy, s0[0] * sx, s0[1] * sy, SURROUND)
            z = np.array([cx - c0[0], cy - c0[1], sx - 1, sy - 1]) / np.asarray(motion.std)
            post = lik / 0.5 - 0.5 * np.sum(z**2) + extra[i, j]
            if post > best[0]:
                best = (post, (cx, cy, sx, sy))
    np.testing.assert_allclose(np.asarray(got.center), best[1][:2])
    np.testing.assert_allclose(np.asarray(got.scale), best[1][2:], rtol=1e-6)
    np.testing.assert_allclose(float(got.log_posterior), best[0], rtol=1e-4, atol=1e-4)
    kw = dict(valid=ss.valid_rectangle(valid), prev_center=c0, prev_size=s0, centers=centers,
              scales=SCALES, motion=motion, temperature=1.0)
    with pytest.raises(ValueError, match="scale_log_likelihood must be"):
        ss.map_search(conf, scale_log_likelihood=np.zeros(3), **kw)
    with pytest.raises(ValueError, match="confidence must be"):
        ss.map_search(np.stack([conf, conf]), **kw)
