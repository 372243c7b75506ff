"""Tracking many sequences at once against tracking them one by one, measured interleaved.

Each round times, one right after the other and all compiled beforehand: a loop of
:func:`jvtrack.track` over the sequences (one by one), one :func:`jvtrack.track_many` call
(threads), and optionally one vmapped ``driver.track_batch`` call (every sequence zero-padded
to the longest and largest). The speed of a shared machine drifts over minutes, so each
ratio is taken within a round, and the median over the rounds is reported. Used by
benchmarks/trackers.py and benchmarks/concept_speed.py.
"""
from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack import api
from jvtrack.trackers import driver, get_tracker


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def _vmapped_call(method, seqs, frames):
    """A function that runs one compiled ``driver.track_batch`` over all sequences."""
    tracker = get_tracker(method)
    batch, _, lengths, hws = driver.pad_batch(frames, [s.boxes for s in seqs])
    args = (tracker, jnp.asarray(batch),
            jnp.asarray(np.stack([s.boxes[0] for s in seqs]), jnp.float32),
            jnp.asarray(lengths), jnp.asarray(hws))
    _, options = api.tracker_options(method, None, None, None)  # with the weights, if any
    return lambda: jax.block_until_ready(driver.track_batch(*args, **options))


def interleaved(method, seqs, frames, *, rounds: int = 3, vmapped: bool = True) -> dict:
    """FPS per round of the three ways (frames counted after each first frame) and the
    median ratios to one by one.

    Returns ``{"rounds", "track_many_threads", "one_by_one_fps": [R], "track_many_fps": [R],
    "track_many_ratio"}``, plus ``"vmapped_fps": [R], "vmapped_ratio"`` when ``vmapped``.
    """
    if rounds < 1:
        raise ValueError(f"rounds must be >= 1, got {rounds}")
    boxes = [s.boxes[0] for s in seqs]
    ways = {
        "one_by_one": lambda: [api.track(f, b, method=method) for f, b in zip(frames, boxes)],
        "track_many": lambda: api.track_many(frames, boxes, method=method),
    }
    if vmapped:
        ways["vmapped"] = _vmapped_call(method, seqs, frames)
    for run in ways.values():  # compile every shape, start the threads
        run()
    count = sum(len(f) - 1 for f in frames)
    fps = {name: [] for name in ways}
    for _ in range(rounds):
        for name, run in ways.items():
            fps[name].append(count / _timed(run))
    out = {"rounds": rounds, "track_many_threads": api.thread_count(),
           **{f"{name}_fps": values for name, values in fps.items()}}
    for name in ways:
        if name != "one_by_one":
            out[f"{name}_ratio"] = float(np.median(np.divide(fps[name], fps["one_by_one"])))
    return out
