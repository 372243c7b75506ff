import functools

import jax
import numpy as np
import pytest

from jvtrack.kernels import hough

OFFSETS = ((0, 0), (3, -2), (-4, 1), (2, 5), (-1, -6))


def _votes_reference(weights, offsets):
    """Scatter form of 5.3: every pixel p votes weights[p, k] at p - offsets[k]."""
    h, w, _ = weights.shape
    out = np.zeros((h, w))
    for y in range(h):
        for x in range(w):
            for k, (dx, dy) in enumerate(offsets):
                cx, cy = x - dx, y - dy
                if 0 <= cx < w and 0 <= cy < h:
                    out[cy, cx] += weights[y, x, k]
    return out


def _scores_reference(votes, sigma, radius):
    """5.5 / 5.6 as a direct double sum over each candidate's (2r+1)^2 neighbourhood."""
    h, w = votes.shape
    g = np.exp(-(np.arange(-radius, radius + 1) ** 2) / (2 * sigma**2))
    g /= g.sum()
    out = np.zeros((h, w))
    for y in range(h):
        for x in range(w):
            for dy in range(-radius, radius + 1):
                for dx in range(-radius, radius + 1):
                    if 0 <= y + dy < h and 0 <= x + dx < w:
                        out[y, x] += g[dy + radius] * g[dx + radius] * votes[y + dy, x + dx]
    return out


VOTE = jax.jit(functools.partial(hough.vote_map, offsets=OFFSETS))
SCORE = jax.jit(hough.gaussian_scores, static_argnames="radius")


@pytest.fixture(scope="module")
def weights():
    return np.random.default_rng(0).random((13, 17, len(OFFSETS))).astype(np.float32)


def test_vote_map_matches_scatter_reference(weights):
    ref = _votes_reference(weights, OFFSETS)
    np.testing.assert_allclose(np.asarray(hough.vote_map(weights, offsets=OFFSETS)), ref, rtol=1e-5)
    np.testing.assert_allclose(np.asarray(VOTE(weights)), ref, rtol=1e-5)


def test_gaussian_scores_match_reference(weights):
    votes = _votes_reference(weights, OFFSETS).astype(np.float32)
    ref = _scores_reference(votes, 1.7, 3)
    np.testing.assert_allclose(
        np.asarray(SCORE(votes, sigma=1.7, radius=3)), ref, rtol=1e-5, atol=1e-6
    )
    np.testing.assert_allclose(
        np.asarray(hough.gaussian_scores(votes, sigma=1.7, radius=3)), ref, rtol=1e-5, atol=1e-6
    )


def test_template_votes_for_its_center():
    # pixels of a shape around (9, 6) whose codebook is exactly their displacement
    h, w = 14, 20
    weights = np.zeros((h, w, len(OFFSETS)), np.float32)
    for k, (dx, dy) in enumerate(OFFSETS):
        weights[6 + dy, 9 + dx, k] = 1.0
    best = hough.peak(SCORE(VOTE(weights), sigma=1.0, radius=2))
    np.testing.assert_array_equal(np.asarray(best.center), [9, 6])


def test_peak_and_vmap_equals_loop(weights):
    batch = np.stack([weights, weights[::-1], weights[:, ::-1]])
    run = lambda wts, s: hough.peak(SCORE(VOTE(wts), sigma=s, radius=2))
    sigmas = np.array([1.0, 1.5, 2.0], np.float32)
    got = jax.vmap(run)(batch, sigmas)
    for i in range(3):
        one = run(batch[i], sigmas[i])
        np.testing.assert_allclose(np.asarray(got.center[i]), np.asarray(one.center))
        np.testing.assert_allclose(np.asarray(got.score[i]), np.asarray(one.score), rtol=1e-6)
        scores = _scores_reference(_votes_reference(batch[i], OFFSETS), float(sigmas[i]), 2)
        y, x = np.unravel_index(np.argmax(scores), scores.shape)
        np.testing.assert_array_equal(np.asarray(one.center), [x, y])


def test_no_retracing(weights):
    VOTE(weights)
    before = VOTE._cache_size()
    VOTE(weights + 1.0)
    assert VOTE._cache_size() == before


def test_bad_shape_is_rejected():
    with pytest.raises(ValueError, match="weights must be"):
        hough.vote_map(np.zeros((4, 4, 2)), offsets=OFFSETS)
