"""Pose stream latency: from ``PoseServer.publish`` on the tracker's thread to a client's receipt.

    python benchmarks/stream_latency.py [--clients 10] [--poses 500] [--rate 100]

The clients (websockets connections) run in a second process, as viewers would, and stamp each
message with CLOCK_MONOTONIC (shared by the processes of one machine) when ``recv`` returns; the
publisher stamps it just before ``publish``. Rows, one run: jvtrack's PoseServer with the
clients; the same with one more client that never reads (stalled: it must not delay the
others); and the peer, the websockets library's own ``broadcast()`` from a plain websockets
server (no latest-pose slots, no per-client tasks). The first 20 poses are warm-up. The
issue's target: a median of at most 5 ms with 10 clients.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import subprocess
import sys
import threading
import time

from websockets.asyncio.client import connect
from websockets.asyncio.server import broadcast, serve

from jvtrack.server import PoseServer
from jvtrack.server.schema import pose_message

WARMUP = 20


def _pose(frame):
    tip = [250.0 + 0.1 * frame, -150.0, 30.0]
    leds = {"red": [285.0, -180.0, 115.0], "green": [233.0, -150.0, 115.0],
            "blue": [233.0, -210.0, 115.0]}
    return pose_message(frame, frame / 100.0, True, "ok", tip, [0.0, 0.33, -0.94], leds)


# ---- the clients' process ----

async def _client(url, latencies):
    mine = []
    latencies.append(mine)
    async with connect(url, compression=None) as ws:
        while True:
            text = await ws.recv()
            now = time.monotonic_ns()
            msg = json.loads(text)
            if "sent_ns" not in msg:
                continue  # the server's hello
            if msg["frame"] < 0:
                return
            mine.append((msg["frame"], now - msg["sent_ns"]))


async def _stalled(url):
    """A client that never reads: the library stops reading its socket after max_queue."""
    ws = await connect(url, compression=None, max_queue=1)
    return ws


async def _clients_main(url, n, stalled):
    latencies = []
    stalled_ws = [await _stalled(url) for _ in range(stalled)]
    tasks = [asyncio.create_task(_client(url, latencies)) for _ in range(n)]
    while len(latencies) < n:
        await asyncio.sleep(0.01)
    await asyncio.sleep(0.2)  # every handshake done
    print("ready", flush=True)
    await asyncio.gather(*tasks)
    for ws in stalled_ws:
        ws.transport.abort()
    print(json.dumps(latencies), flush=True)


# ---- the peer: a plain websockets server and its broadcast() ----

class BroadcastServer:
    """websockets' own fan-out: ``broadcast(connections, text)`` in the server's loop."""

    def __init__(self):
        self.connections = set()
        self._loop = asyncio.new_event_loop()
        threading.Thread(target=self._loop.run_forever, daemon=True).start()
        async def start():
            return await serve(self._handle, "127.0.0.1", 0, compression=None)

        self._server = asyncio.run_coroutine_threadsafe(start(), self._loop).result()
        self.port = self._server.sockets[0].getsockname()[1]
        self.client_count = 0

    async def _handle(self, ws):
        self.connections.add(ws)
        self.client_count = len(self.connections)
        try:
            await ws.wait_closed()
        finally:
            self.connections.discard(ws)

    def publish(self, message):
        self._loop.call_soon_threadsafe(broadcast, self.connections, json.dumps(message))

    def close(self):
        async def stop():
            self._server.close()
            await self._server.wait_closed()
        asyncio.run_coroutine_threadsafe(stop(), self._loop).result(10)
        self._loop.call_soon_threadsafe(self._loop.stop)


# ---- the publisher ----

def measure(server, url, *, clients, stalled, poses, rate):
    """Run the clients' process against ``server``; returns (latencies ms, publish() us)."""
    child = subprocess.Popen(
        [sys.executable, __file__, "--as-clients", url, "--clients", str(clients),
         "--stalled", str(stalled), "--poses", str(poses)],
        stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready", "the clients did not connect"
        deadline = time.monotonic() + 10
        while server.client_count < clients + stalled:
            assert time.monotonic() < deadline, "the server did not see every client"
            time.sleep(0.01)
        publish_us = []
        start = time.monotonic()
        for frame in range(poses):
            time.sleep(max(0.0, start + frame / rate - time.monotonic()))
            msg = _pose(frame)
            msg["sent_ns"] = time.monotonic_ns()
            server.publish(msg)
            publish_us.append((time.monotonic_ns() - msg["sent_ns"]) / 1e3)
        time.sleep(0.2)
        end = _pose(-1)
        end.update(ok=False, tip=None, direction=None, sent_ns=0)
        server.publish(end)
        out, _ = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    per_client = json.loads(out)
    ms = [ns / 1e6 for lat in per_client for frame, ns in lat if frame >= WARMUP]
    received = min(len(lat) for lat in per_client)
    return ms, publish_us[WARMUP:], received


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clients", type=int, default=10)
    parser.add_argument("--poses", type=int, default=500)
    parser.add_argument("--rate", type=float, default=100.0, help="poses per second")
    parser.add_argument("--stalled", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--as-clients", metavar="URL", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.as_clients:
        asyncio.run(_clients_main(args.as_clients, args.clients, args.stalled))
        return 0

    print(f"{args.clients} clients in a second process, {args.poses} poses at {args.rate:g} Hz "
          f"(first {WARMUP} not counted)")
    print("| server | clients | poses received (fewest) | median ms | p90 ms | p99 ms | max ms "
          "| publish() median us |")
    print("|---|---|---|---|---|---|---|---|")
    medians = {}
    rows = (("jvtrack PoseServer", PoseServer, 0), ("jvtrack PoseServer", PoseServer, 1),
            ("websockets broadcast()", BroadcastServer, 0))
    for name, make, stalled in rows:
        server = make() if make is BroadcastServer else make(port=0)
        try:
            ms, pub, received = measure(server, f"ws://127.0.0.1:{server.port}/ws",
                                        clients=args.clients, stalled=stalled,
                                        poses=args.poses, rate=args.rate)
        finally:
            server.close()
        q = statistics.quantiles(ms, n=100)
        medians[(name, stalled)] = statistics.median(ms)
        label = f"{args.clients}" + (f" + {stalled} stalled" if stalled else "")
        print(f"| {name} | {label} | {received} | {statistics.median(ms):.3f} | {q[89]:.3f} "
              f"| {q[98]:.3f} | {max(ms):.3f} | {statistics.median(pub):.1f} |")
    ours = medians[("jvtrack PoseServer", 0)]
    peer = medians[("websockets broadcast()", 0)]
    print(f"median latency, PoseServer / broadcast(): {ours / peer:.2f}; "
          f"target <= 5 ms: {'met' if ours <= 5.0 else 'NOT met'} ({ours:.3f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
