"""The text's moving mean, the Kalman filter and their delays."""
import jax.numpy as jnp
import numpy as np

from jvtrack.stereo import smoothing


def test_moving_mean_is_the_texts_n_plus_one_average():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(40, 3)).astype(np.float32)
    ok = np.ones(40, bool)
    ok[[5, 17, 18]] = False
    got = np.asarray(smoothing.moving_mean(x, ok))
    kept = [i for i in range(40) if ok[i]]
    for i in range(40):
        if not ok[i]:
            assert np.isnan(got[i]).all()
            continue
        prev = [j for j in kept if j <= i][-11:]
        np.testing.assert_allclose(got[i], x[prev].mean(0), atol=1e-5)


def test_delays_of_mean_and_kalman():
    t = np.arange(200) / 30.0
    truth = np.stack([80 * t, 20 * np.sin(t), 0 * t], -1).astype(np.float32)
    noisy = truth + np.random.default_rng(2).normal(0, 0.2, truth.shape).astype(np.float32)
    ok = jnp.ones(200, bool)
    mean = smoothing.moving_mean(noisy, ok)
    assert abs(smoothing.delay(mean, truth) - 5.0) < 0.3  # n / 2 pairs behind
    kal = smoothing.kalman(noisy, ok, smoothing.kalman_params())
    assert smoothing.delay(kal, truth) < 0.5
    resid = np.linalg.norm(np.asarray(kal)[20:] - truth[20:], axis=-1)
    raw = np.linalg.norm(noisy[20:] - truth[20:], axis=-1)
    assert resid.mean() < raw.mean()  # it smooths


def test_kalman_predicts_through_failures():
    x = np.stack([np.arange(30.0), np.zeros(30), np.zeros(30)], -1).astype(np.float32)
    ok = np.ones(30, bool)
    ok[20:25] = False
    out = np.asarray(smoothing.kalman(x, ok, smoothing.kalman_params(r=0.01)))
    assert np.isnan(out[20:25]).all()
    assert abs(out[25, 0] - 25.0) < 0.1  # the velocity carried it across the gap
