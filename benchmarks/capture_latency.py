"""Latency from capture to client: a camera pair grabbed, tracked, and received by 10 clients,
over the WebSocket pose stream and over OpenIGTLink.

    python benchmarks/capture_latency.py [--clients 10] [--poses 300] [--rate 30] [--json FILE]

The input is ``stereo track``'s camera path (``sources.StereoSource.from_captures``: the
capture thread, grab() both then retrieve() both, ``capture_time`` = ``time.time()`` before the
grabs) over two simulated cameras that deliver the simulator's tracing path (60 pairs played
forwards and backwards, 1280 x 720) at ``--rate`` Hz: their grab() waits for the next frame
time, as a camera's does. Each pair is tracked (``track.run``, the compiled pipeline) and its
pose published, as ``stereo track --serve / --igtl`` publishes it, to one transport at a time:

- WebSocket: ``PoseServer``; the pose message carries the pair's ``capture_time`` (an extra
  field, which the server passes on), and each client takes ``time.time()`` when ``recv``
  returns;
- OpenIGTLink: ``IGTLServer`` (TRANSFORM, POINT, STRING per pose); each client reads the
  messages off its socket and takes ``time.time()`` when a pose's last message (its STRING
  status) is complete; the n-th status is the n-th pose.

The clients (asyncio, one second process, as navigation programs or viewers would be) share
the machine's clock with the tracker. Per transport: the median, 95th percentile and maximum
of capture -> client over every client and pose (the first ``WARMUP`` poses not counted), and
of capture -> publish (the pair waiting for the tracker, and tracked) in the same run.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from jvtrack.server import PoseServer, schema
from jvtrack.server.igtl_server import IGTLServer
from jvtrack.stereo import pipeline, simulate, sources, table, track

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_record  # noqa: E402

WARMUP = 20
IGTL_HEADER = struct.Struct(">H12s20sQQQ")  # version, type, device, timestamp, body size, crc


class SimulatedCamera:
    """A camera at ``rate`` Hz over BGR frames (a ``cv2.VideoCapture`` stand-in): ``grab()``
    waits for the next frame time, shared by the cameras of one ``clock`` (synchronized
    cameras), and fails after ``count`` frames."""

    def __init__(self, frames, clock, count):
        self.frames, self.clock, self.count, self.k = frames, clock, count, 0

    def grab(self):
        if self.k >= self.count:
            return False
        time.sleep(max(0.0, self.clock.frame_time(self.k) - time.perf_counter()))
        self.k += 1
        return True

    def retrieve(self):
        return True, self.frames[(self.k - 1) % len(self.frames)]

    def release(self):
        pass


class FrameClock:
    def __init__(self, rate):
        self.rate, self.start = rate, None
        self._lock = threading.Lock()

    def frame_time(self, k):
        with self._lock:
            if self.start is None:
                self.start = time.perf_counter()
        return self.start + k / self.rate


# ---- the clients' process ----

async def _ws_client(url, out):
    from websockets.asyncio.client import connect

    mine = []
    out.append(mine)
    async with connect(url, compression=None) as ws:
        while True:
            msg = json.loads(await ws.recv())
            now = time.time()
            if msg.get("type") != "pose":
                continue
            if msg["frame"] < 0:
                return
            mine.append(now - msg["capture_time"])


async def _igtl_client(host, port, out):
    mine = []
    out.append(mine)
    reader, writer = await asyncio.open_connection(host, port)
    try:
        while True:
            header = await reader.readexactly(IGTL_HEADER.size)
            _, kind, _, _, size, _ = IGTL_HEADER.unpack(header)
            body = await reader.readexactly(size)
            if kind.rstrip(b"\0") == b"STRING":
                now = time.time()
                if body.endswith(b"end"):
                    return
                mine.append(now)
    finally:
        writer.close()


async def _clients_main(transport, address, n):
    out = []
    if transport == "ws":
        tasks = [asyncio.create_task(_ws_client(address, out)) for _ in range(n)]
    else:
        host, port = address.rsplit(":", 1)
        tasks = [asyncio.create_task(_igtl_client(host, int(port), out)) for _ in range(n)]
    while len(out) < n:
        await asyncio.sleep(0.01)
    await asyncio.sleep(0.3)  # every connection made
    print("ready", flush=True)
    await asyncio.gather(*tasks)
    print(json.dumps(out), flush=True)


# ---- the tracker's process ----

def measure(transport, frames, geom, *, clients, poses, rate):
    """One transport: (capture -> client s, capture -> publish s (WARMUP poses left out), poses
    published, the fewest poses a client received)."""
    server = PoseServer(port=0) if transport == "ws" else IGTLServer(port=0)
    address = (f"ws://127.0.0.1:{server.port}/ws" if transport == "ws"
               else f"127.0.0.1:{server.port}")
    child = subprocess.Popen([sys.executable, __file__, "--as-clients", transport, address,
                              "--clients", str(clients)], stdout=subprocess.PIPE, text=True)
    captured, to_publish = [], []
    try:
        assert child.stdout.readline().strip() == "ready", "the clients did not connect"
        deadline = time.monotonic() + 10
        while server.client_count < clients:
            assert time.monotonic() < deadline, "the server did not see every client"
            time.sleep(0.01)
        clock = FrameClock(rate)
        cams = [SimulatedCamera([cv2.cvtColor(f, cv2.COLOR_RGB2BGR) for f in side], clock,
                                poses) for side in frames]
        source = sources.StereoSource.from_captures(*cams)

        def publish(pair):
            message = schema.pair_message(pair)
            message["capture_time"] = pair.capture_time
            server.publish(message)
            to_publish.append(time.time() - pair.capture_time)
            captured.append(pair.capture_time)

        try:
            track.run(source, geom, on_pair=publish)
        finally:
            source.close()
        time.sleep(0.3)
        end = schema.pose_message(-1, 0.0, False, "end", None, None, None)
        end["capture_time"] = 0.0
        server.publish(end)
        out, _ = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
        server.close()
    per_client = json.loads(out)
    received = min(len(c) for c in per_client)  # PoseServer may skip poses for a slow client
    if transport == "igtl":  # the n-th status is the n-th pose: every one must have arrived
        assert received == len(captured), f"an OpenIGTLink client missed poses: {received}"
        per_client = [[got - cap for got, cap in zip(c, captured)] for c in per_client]
    latency = [s for c in per_client for s in c[WARMUP:]]
    return latency, to_publish[WARMUP:], len(captured), received


def _stats(seconds):
    ms = np.asarray(seconds) * 1e3
    return {"median_ms": float(np.median(ms)), "p95_ms": float(np.percentile(ms, 95)),
            "max_ms": float(ms.max()), "samples": int(ms.size)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clients", type=int, default=10)
    parser.add_argument("--poses", type=int, default=300)
    parser.add_argument("--rate", type=float, default=30.0, help="camera pairs per second")
    parser.add_argument("--json", metavar="FILE", help="also write the numbers and the run")
    parser.add_argument("--as-clients", nargs=2, metavar=("TRANSPORT", "ADDRESS"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.as_clients:
        asyncio.run(_clients_main(*args.as_clients, args.clients))
        return 0
    context = run_record.start()
    scene = simulate.default_scene()
    renderer = simulate.Renderer(scene, seed=0)
    reg = table.register(scene.rig, *renderer.registration_pair(), layout=scene.layout)
    rot, tip, _ = simulate.tracing_path(n=240)
    lefts, rights = renderer.sequence(rot[::4], tip[::4])
    order = np.r_[np.arange(len(lefts)), np.arange(len(lefts) - 2, 0, -1)]  # to and fro
    frames = (lefts[order], rights[order])
    geom = pipeline.make_geometry(scene.rig, T_table_left=reg.T_table_left,
                                  tip_offset=scene.holder.tip_offset)
    track.run(zip(lefts[:3], rights[:3]), geom)  # compile
    print(f"{args.clients} clients per transport in a second process; {args.poses} camera "
          f"pairs (1280x720) at {args.rate:g} Hz, tracked and published; first {WARMUP} not "
          "counted")
    print("| transport | clients | poses (fewest received) | capture -> client median ms | "
          "p95 ms | max ms | capture -> publish median ms | p95 ms |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    results = {}
    for transport, name in (("ws", "WebSocket (PoseServer)"), ("igtl", "OpenIGTLink (IGTLServer)")):
        latency, publish, n, received = measure(transport, frames, geom, clients=args.clients,
                                      poses=args.poses, rate=args.rate)
        c, p = _stats(latency), _stats(publish)
        results[transport] = {"capture_to_client": c, "capture_to_publish": p, "poses": n,
                              "fewest_received": received}
        print(f"| {name} | {args.clients} | {n} ({received}) | {c['median_ms']:.2f} | "
              f"{c['p95_ms']:.2f} | {c['max_ms']:.2f} | {p['median_ms']:.2f} | "
              f"{p['p95_ms']:.2f} |", flush=True)
    if args.json:
        run_record.write(args.json, context, {"clients": args.clients, "rate_hz": args.rate,
                                              "transports": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
