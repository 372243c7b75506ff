"""serve_replay: a traj.csv streamed at its recorded rate, once or looping."""

import asyncio
import json
import threading
import time

import pytest
from websockets.asyncio.client import connect

from jvtrack.server import schema, serve_replay
from jvtrack.server.replay import replay_schedule


def write_traj(path, n, *, rate=None, hidden=()):
    """A small traj.csv: tip moving along x, frames in ``hidden`` not tracked."""
    rows = []
    for i in range(n):
        ok = i not in hidden
        row = {"frame": i, "ok": ok, "reason": "ok" if ok else "missing"}
        vals = {"tip": (10.0 * i, -150.0, 20.0), "dir": (0.0, 0.0, -1.0),
                "red": (10.0 * i + 30, -150.0, 110.0), "green": (10.0 * i - 15, -124.0, 110.0),
                "blue": (10.0 * i - 15, -176.0, 110.0)}
        for name, v in vals.items():
            for axis, x in zip("xyz", v):
                row[f"{name}_{axis}"] = x if ok else float("nan")
        if rate is not None:
            row["t"] = i / rate
        rows.append(row)
    schema.write_trajectory(path, rows)
    return path


def run_replay(path, *, loop, until_frames, **kw):
    """Start serve_replay in a thread, collect (arrival time, message) of the poses a client
    receives until ``until_frames`` have arrived; stop the replay and return them."""
    ready = threading.Event()
    stop = threading.Event()
    servers = []

    def on_ready(server):
        servers.append(server)
        ready.set()

    thread = threading.Thread(target=serve_replay, args=(path,),
                              kwargs=dict(port=0, loop=loop, stop=stop, on_ready=on_ready, **kw))
    thread.start()
    try:
        assert ready.wait(10)

        async def collect():
            got = []
            async with connect(f"ws://127.0.0.1:{servers[0].port}/ws") as ws:
                while len(got) < until_frames:
                    msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
                    if msg["type"] == "pose":
                        got.append((time.monotonic(), msg))
            return got

        return asyncio.run(collect())
    finally:
        stop.set()
        thread.join(10)
        assert not thread.is_alive()


def test_replay_streams_the_file_at_its_rate(tmp_path):
    path = write_traj(tmp_path / "traj.csv", 200, rate=50.0, hidden={5})
    got = run_replay(path, loop=False, until_frames=20)
    frames = [m["frame"] for _, m in got]
    assert frames == sorted(set(frames))  # in file order
    # at least 19 intervals of 20 ms: the replay is paced, not sent at once
    assert got[-1][0] - got[0][0] >= 0.3
    expected = {m["frame"]: m for m in schema.read_trajectory(path)}
    for _, msg in got:
        assert msg == {"type": "pose", **expected[msg["frame"]]}
    if 5 in frames:
        assert got[frames.index(5)][1]["ok"] is False


def test_replay_loops(tmp_path):
    path = write_traj(tmp_path / "traj.csv", 6, rate=100.0)
    frames = [m["frame"] for _, m in run_replay(path, loop=True, until_frames=20)]
    assert frames.count(0) >= 2 and max(frames) == 5  # started over at least once
    restarts = [i for i in range(1, len(frames)) if frames[i] < frames[i - 1]]
    assert all(frames[i] == 0 for i in restarts)


def test_replay_without_t_uses_the_default_rate(tmp_path):
    path = write_traj(tmp_path / "traj.csv", 4)
    offsets, pause = replay_schedule(schema.read_trajectory(path))
    assert offsets == pytest.approx([i / schema.DEFAULT_RATE_HZ for i in range(4)])
    assert pause == pytest.approx(1 / schema.DEFAULT_RATE_HZ)


def test_replay_refuses_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        serve_replay(tmp_path / "missing.csv", port=0)
    empty = write_traj(tmp_path / "empty.csv", 0)
    with pytest.raises(ValueError, match="no poses"):
        serve_replay(empty, port=0)
    poses = schema.read_trajectory(write_traj(tmp_path / "t.csv", 3, rate=10.0))
    poses[2]["t"] = 0.05
    with pytest.raises(ValueError, match="t goes from 0.1 to 0.05 at frame 2"):
        replay_schedule(poses, path="t.csv")
