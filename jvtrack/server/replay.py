"""Replay a recorded traj.csv over the pose stream (the paper's "pre-recorded trace for
training")."""

from __future__ import annotations

import math
import statistics
import sys
import threading
import time

from jvtrack.server import schema
from jvtrack.server.pose_server import PoseServer


def replay_schedule(poses: list[dict], *, path="trajectory") -> tuple[list[float], float]:
    """Send times of ``poses`` (seconds after the first) and the pause before a loop restarts.

    poses: stream messages in file order, each with its ``t`` (seconds). Raises ValueError
    naming the first pose whose t is not finite or goes back in time. The pause is the median
    frame interval (1 / ``schema.DEFAULT_RATE_HZ`` when it cannot be told).
    """
    if not poses:
        raise ValueError(f"{path}: no poses to replay")
    times = [float(p["t"]) for p in poses]
    for i, (a, b) in enumerate(zip(times, times[1:])):
        if not (math.isfinite(a) and math.isfinite(b)) or b < a:
            raise ValueError(f"{path}: t goes from {a} to {b} at frame {poses[i + 1]['frame']}")
    steps = [b - a for a, b in zip(times, times[1:]) if b > a]
    pause = statistics.median(steps) if steps else 1.0 / schema.DEFAULT_RATE_HZ
    return [t - times[0] for t in times], pause


def serve_replay(
    csv_path, *, host="127.0.0.1", port=8765, token=None, loop=True, scene=None, ssl=None,
    stop=None, on_ready=None, igtl=None,
):
    """Serve the viewer and stream a traj.csv's poses at their recorded rate; blocks.

    csv_path: a traj.csv (``schema.read_trajectory``; its ``t`` column gives the rate,
    ``frame / DEFAULT_RATE_HZ`` without one). host, port, token, scene, ssl: as ``PoseServer``.
    loop: start over after the last pose (forever) or return after one pass. stop: a
    threading.Event that ends the replay when set. on_ready: called with the running PoseServer
    before the first pose (otherwise one line with the viewer's address goes to stderr). igtl:
    a running ``igtl_server.IGTLServer`` that is sent every pose too (the caller closes it).
    Raises FileNotFoundError / ValueError for a missing or malformed file and the server's
    ValueError (busy port, token).
    """
    poses = schema.read_trajectory(csv_path)
    offsets, pause = replay_schedule(poses, path=csv_path)
    stop = threading.Event() if stop is None else stop
    with PoseServer(host, port, token, scene=scene, ssl=ssl) as server:
        if on_ready is None:
            print(
                f"replaying {len(poses)} poses of {csv_path} at {server.url} "
                f"(stream at /ws{'' if loop else ', once'}); Ctrl-C stops",
                file=sys.stderr,
            )
        else:
            on_ready(server)
        while True:
            start = time.monotonic()
            for pose, offset in zip(poses, offsets):
                if stop.wait(max(0.0, start + offset - time.monotonic())):
                    return
                server.publish(pose)
                if igtl is not None:
                    igtl.publish(pose)
            if not loop or stop.wait(pause):
                return
