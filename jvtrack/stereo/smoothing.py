"""Smoothing of the tip's trace, and the delay it costs.

``moving_mean``: the text's smoothing (7.3.2): "the average of the n = 10 previous locations
plus the current one", i.e. the mean of the last n + 1 measured positions (tracked pairs only;
failed pairs neither enter the window nor get a smoothed value). For motion at a constant
velocity it lags by n / 2 pairs, the delay of Figure 7.7.

``kalman``: a constant-velocity Kalman filter (state: position and velocity, white-noise
acceleration of spectral density q, measurement noise r per axis); failed pairs only predict.
It follows a steady motion without lag and smooths about as much for small q / r.

Both are written as pure ``init``/``update`` pairs (for a live stream, one pair at a time) and
as ``lax.scan`` over a whole trace; ``delay`` measures the lag of a smoothed trace against the
truth.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

TEXT_N = 10  # previous locations averaged with the current one (7.3.2)


class MeanState(NamedTuple):
    buffer: jax.Array  # (n + 1, 3) last measured positions (ring buffer)
    count: jax.Array  # () int32 positions stored (<= n + 1)
    head: jax.Array  # () int32 next slot


def mean_init(*, n=TEXT_N) -> MeanState:
    return MeanState(jnp.zeros((n + 1, 3), jnp.float32), jnp.int32(0), jnp.int32(0))


def mean_update(state: MeanState, position, ok):
    """Add a measured position (3,) if ok; returns (state, smoothed (3,), NaN when not ok)."""
    size = state.buffer.shape[0]
    buf = jnp.where(ok, state.buffer.at[state.head].set(position), state.buffer)
    count = jnp.where(ok, jnp.minimum(state.count + 1, size), state.count)
    head = jnp.where(ok, (state.head + 1) % size, state.head)
    used = jnp.arange(size) < count
    mean = jnp.sum(jnp.where(used[:, None], buf, 0.0), 0) / jnp.maximum(count, 1)
    return MeanState(buf, count, head), jnp.where(ok, mean, jnp.nan)


class KalmanState(NamedTuple):
    x: jax.Array  # (6,) position (3) and velocity (3)
    P: jax.Array  # (6, 6) covariance
    started: jax.Array  # () bool, a measurement has been seen


class KalmanParams(NamedTuple):
    dt: jax.Array  # () s between pairs
    q: jax.Array  # () acceleration noise spectral density, unit^2 / s^3
    r: jax.Array  # () measurement noise std, unit


def kalman_params(*, dt=1 / 30, q=2.0e4, r=0.2) -> KalmanParams:
    """Kalman parameters: dt the time between pairs (s), q the acceleration noise spectral
    density (unit^2 / s^3), r the measurement noise std (unit). The defaults are for a hand-held
    scalpel in mm at 30 pairs/s; the demo reports the delay they give (metrics.json,
    ``smoothing.kalman_delay_frames``)."""
    return KalmanParams(jnp.float32(dt), jnp.float32(q), jnp.float32(r))


def kalman_init() -> KalmanState:
    return KalmanState(jnp.zeros(6, jnp.float32), jnp.eye(6, dtype=jnp.float32),
                       jnp.bool_(False))


def kalman_update(state: KalmanState, position, ok, params: KalmanParams):
    """Predict, then correct with a measured position (3,) if ok. Returns (state, filtered
    position (3,), NaN when not ok)."""
    dt, q, r = params.dt, params.q, params.r
    eye = jnp.eye(3, dtype=jnp.float32)
    zero = jnp.zeros((3, 3), jnp.float32)
    f = jnp.block([[eye, dt * eye], [zero, eye]])
    qm = q * jnp.block([[dt**3 / 3 * eye, dt**2 / 2 * eye], [dt**2 / 2 * eye, dt * eye]])
    x = f @ state.x
    p = f @ state.P @ f.T + qm
    h = jnp.concatenate([eye, zero], axis=1)
    s = h @ p @ h.T + r**2 * eye
    k = p @ h.T @ jnp.linalg.inv(s)
    x_upd = x + k @ (position - h @ x)
    p_upd = (jnp.eye(6) - k @ h) @ p
    # the first measurement starts the filter: position known to r, velocity unknown
    x0 = jnp.concatenate([position, jnp.zeros(3, jnp.float32)])
    p0 = jnp.diag(jnp.array([r**2] * 3 + [1e6] * 3, jnp.float32))
    use = ok & state.started
    new_x = jnp.where(use, x_upd, jnp.where(ok, x0, x))
    new_p = jnp.where(use, p_upd, jnp.where(ok, p0, p))
    new_state = KalmanState(jnp.where(ok | state.started, new_x, state.x),
                            jnp.where(ok | state.started, new_p, state.P), state.started | ok)
    return new_state, jnp.where(ok, new_x[:3], jnp.nan)


@functools.partial(jax.jit, static_argnames="n")
def moving_mean(positions, ok, *, n=TEXT_N):
    """Smoothed trace (T, 3) of positions (T, 3) float32 with ok (T,) bool; NaN where not ok."""
    def body(s, inp):
        return mean_update(s, inp[0], inp[1])

    return lax.scan(body, mean_init(n=n), (positions, ok))[1]


@jax.jit
def kalman(positions, ok, params: KalmanParams):
    """Kalman-filtered trace (T, 3) of positions (T, 3) with ok (T,); NaN where not ok."""
    def body(s, inp):
        return kalman_update(s, inp[0], inp[1], params)

    return lax.scan(body, kalman_init(), (positions, ok))[1]


def delay(smoothed, truth, *, max_lag=30):
    """Lag in pairs (float) of a smoothed trace (T, 3) behind the true one (T, 3): the shift
    L minimizing the mean squared distance between smoothed[t] and truth[t - L] over the pairs
    where both exist, at integer L in 0..max_lag, refined by a parabola through the minimum
    and its neighbours. numpy, for reports."""
    s, g = np.asarray(smoothed, float), np.asarray(truth, float)
    max_lag = max(0, min(max_lag, len(s) - 2))
    costs = []
    for lag in range(max_lag + 1):
        a, b = s[lag:], g[: len(g) - lag]
        good = np.all(np.isfinite(a), -1) & np.all(np.isfinite(b), -1)
        costs.append(np.mean(np.sum((a[good] - b[good]) ** 2, -1)) if good.any() else np.inf)
    costs = np.asarray(costs)
    k = int(np.argmin(costs))
    if 0 < k < max_lag:
        c0, c1, c2 = costs[k - 1], costs[k], costs[k + 1]
        den = c0 - 2 * c1 + c2
        return float(k + (0.5 * (c0 - c2) / den if den > 0 else 0.0))
    return float(k)
