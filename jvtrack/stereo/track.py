"""Tracking a stream of stereo pairs one at a time: poses and online smoothing.

``StreamTracker`` wraps the jitted ``pipeline.step`` (one compiled function per frame size)
and the online smoothing (``smoothing.mean_update`` / ``kalman_update``); each pair gives a
``TrackedPair`` of numpy values. Its traj.csv row and stream message are the pose stream's
(``jvtrack.server.schema.pair_row`` / ``pair_message``), which sits above this package.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.stereo import pipeline, smoothing

SMOOTHERS = ("none", "mean", "kalman")

_mean_step = jax.jit(smoothing.mean_update)
_kalman_step = jax.jit(smoothing.kalman_update)


class TrackedPair(NamedTuple):
    """One pair of a stream, tracked (numpy; coordinates in the geometry's output frame)."""

    frame: int  # pair index, from 0
    t: float  # seconds since the first pair
    ok: bool  # the pose is valid
    reason: int  # jvtrack.stereo.reasons code (0 when ok)
    tip: np.ndarray  # (3,) float32 per-pair tip (NaN when not ok)
    direction: np.ndarray  # (3,) float32 unit normal T / |T| of (7.5)
    leds: np.ndarray  # (3, 3) float32 red, green, blue LED positions
    smoothed: np.ndarray | None  # (3,) float32 smoothed tip, or None without smoothing
    capture_time: float = math.nan  # Unix time the cameras grabbed the pair, s (NaN: unknown)


class StreamTracker:
    """Online tracker: ``pair = tracker(left, right, t)`` (a ``TrackedPair``) per pair.

    geom: ``pipeline.make_geometry``; smooth: one of ``SMOOTHERS``; config, params: the
    pipeline's (defaults when None); fps: the pair rate the Kalman filter assumes, Hz.
    """

    def __init__(self, geom, *, smooth="none", config=None, params=None, fps=30.0):
        if smooth not in SMOOTHERS:
            raise ValueError(f"smoothing must be one of {SMOOTHERS}, got {smooth!r}")
        self.geom, self.smooth = geom, smooth
        self.config = config or pipeline.PipelineConfig()
        self.params = params or pipeline.default_params()
        self.state = pipeline.init_state()
        self.kparams = smoothing.kalman_params(dt=1.0 / fps)
        self.sstate = smoothing.kalman_init() if smooth == "kalman" else smoothing.mean_init()
        self.frame = 0

    def __call__(self, left, right, t, *, frame=None, capture_time=math.nan):
        """Track one pair; ``frame``: its index (default: one more than the last pair's),
        ``capture_time``: when it was grabbed (``sources.StereoPair``)."""
        if frame is not None:
            self.frame = int(frame)
        self.state, pose = pipeline.step_jit(
            self.state, jax.device_put(left), jax.device_put(right), self.geom,
            config=self.config, params=self.params,
        )
        pose = jax.tree_util.tree_map(np.asarray, pose)
        smoothed = None
        if self.smooth != "none":
            if self.smooth == "mean":
                self.sstate, sm = _mean_step(self.sstate, jnp.asarray(pose.tip), pose.ok)
            else:
                self.sstate, sm = _kalman_step(self.sstate, jnp.asarray(pose.tip), pose.ok,
                                               self.kparams)
            smoothed = np.asarray(sm)
        pair = TrackedPair(self.frame, float(t), bool(pose.ok), int(pose.reason), pose.tip,
                           pose.direction, pose.leds, smoothed, float(capture_time))
        self.frame += 1
        return pair


def run(pairs, geom, *, smooth="none", on_pair=None, progress=None, fps=None):
    """Track an iterable of pairs, (left, right) or ``sources.StereoPair`` (its index and
    capture time kept); returns their ``TrackedPair`` list.

    ``on_pair(pair)`` is called per pair as soon as its pose is computed (e.g. to publish it);
    t is the wall-clock time since the first pair, or ``frame / fps`` when ``fps`` is given
    (recorded input; frame: the pair's index in its input). progress: wraps the iterable (a
    progress bar), or None.
    """
    tracker = StreamTracker(geom, smooth=smooth, fps=fps or 30.0)
    out, start = [], time.perf_counter()
    for i, item in enumerate(pairs if progress is None else progress(pairs)):
        recorded = hasattr(item, "capture_time")  # a StereoPair (a tuple has .index too)
        frame, capture_time = (item.index, item.capture_time) if recorded else (i, math.nan)
        t = frame / fps if fps else time.perf_counter() - start
        pair = tracker(item[0], item[1], t, frame=frame, capture_time=capture_time)
        out.append(pair)
        if on_pair is not None:
            on_pair(pair)
    return out
