"""Tracking a stream of stereo pairs one at a time: poses, smoothing, rows and messages.

``StreamTracker`` wraps the jitted ``pipeline.step`` (one compiled function per frame size)
and the online smoothing (``smoothing.mean_update`` / ``kalman_update``); each pair gives a
traj.csv row (``messages.COLUMNS`` plus ``t`` and, when smoothing, ``smooth_*``) and a stream
message (``messages.pose_message``; its tip is the smoothed one when smoothing is on).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.stereo import messages, pipeline, reasons, smoothing

SMOOTHERS = ("none", "mean", "kalman")

_mean_step = jax.jit(smoothing.mean_update)
_kalman_step = jax.jit(smoothing.kalman_update)


def pose_row(frame, t, ok, reason, tip, direction, leds, *, smoothed=None) -> dict:
    """A traj.csv row (``messages.write_trajectory``) from one pose: leds (3, 3) red, green,
    blue; smoothed (3,) or None (no smooth_* columns)."""
    row = {"frame": int(frame), "ok": bool(ok), "reason": reasons.name(reason), "t": float(t)}
    for name, vec in (("tip", tip), ("dir", direction)):
        row.update({f"{name}_{a}": float(v) for a, v in zip("xyz", vec)})
    for k, color in enumerate(messages.COLORS):
        row.update({f"{color}_{a}": float(v) for a, v in zip("xyz", leds[k])})
    if smoothed is not None:
        row.update({c: float(v) for c, v in zip(messages.SMOOTH_COLUMNS, smoothed)})
    return row


class StreamTracker:
    """Online tracker: ``row, message = tracker(left, right, t)`` per pair."""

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

    def __call__(self, left, right, t):
        self.state, pose = pipeline.step_jit(
            self.state, jax.device_put(left), jax.device_put(right), self.geom,
            config=self.config, params=self.params,
        )
        pose = jax.tree_util.tree_map(np.asarray, pose)
        tip, smoothed = pose.tip, None
        if self.smooth != "none":
            if self.smooth == "mean":
                self.sstate, sm = _mean_step(self.sstate, jnp.asarray(pose.tip), pose.ok)
            else:
                self.sstate, sm = _kalman_step(self.sstate, jnp.asarray(pose.tip), pose.ok,
                                               self.kparams)
            tip = smoothed = np.asarray(sm)
        row = pose_row(self.frame, t, pose.ok, pose.reason, pose.tip, pose.direction,
                       pose.leds, smoothed=smoothed)
        leds = {c: pose.leds[k] for k, c in enumerate(messages.COLORS)}
        msg = messages.pose_message(self.frame, t, pose.ok, row["reason"], tip,
                                    pose.direction, leds)
        self.frame += 1
        return row, msg


def run(pairs, geom, *, smooth="none", publish=None, progress=None, fps=None):
    """Track an iterable of (left, right) pairs; returns the traj.csv rows. ``publish(msg)``
    is called per pair as soon as its pose is computed; t is the wall-clock time since the
    first pair, or ``frame / fps`` when ``fps`` is given (recorded input)."""
    tracker = StreamTracker(geom, smooth=smooth, fps=fps or 30.0)
    rows, start = [], time.perf_counter()
    for i, (left, right) in enumerate(pairs if progress is None else progress(pairs)):
        t = i / fps if fps else time.perf_counter() - start
        row, msg = tracker(left, right, t)
        rows.append(row)
        if publish is not None:
            publish(msg)
    return rows
