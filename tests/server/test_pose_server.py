"""PoseServer: fan-out to many clients, stalled clients, bad client messages, disconnects, the
token, a busy port and the static files."""

import asyncio
import json
import shutil
import socket
import ssl
import subprocess
import threading
import time
import urllib.error
import urllib.request

import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

from jvtrack.server import PoseServer
from jvtrack.server.pose_server import is_loopback, token_matches
from jvtrack.server.scene import viewer_scene
from jvtrack.server.schema import MAX_MESSAGE_BYTES


def ws_url(server, query=""):
    return f"ws://127.0.0.1:{server.port}/ws{query}"


async def recv_json(ws, timeout=5.0):
    return json.loads(await asyncio.wait_for(ws.recv(), timeout))


async def recv_until_frame(ws, frame, timeout=10.0):
    """Poses received until one with ``frame`` arrives (list of frames, in order)."""
    frames = []
    deadline = time.monotonic() + timeout
    while not frames or frames[-1] != frame:
        msg = await recv_json(ws, max(0.01, deadline - time.monotonic()))
        if msg["type"] == "pose":
            frames.append(msg["frame"])
    return frames


async def wait_until(condition, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "condition not reached in time"
        await asyncio.sleep(0.02)


def test_publish_reaches_ten_clients(server, pose):
    async def scenario():
        clients = [await connect(ws_url(server)) for _ in range(10)]
        for ws in clients:
            hello = await recv_json(ws)
            assert hello["type"] == "hello" and hello["scene"]["unit"] == "mm"
        assert server.client_count == 10
        for frame in range(5):  # one at a time: every client gets every pose, unchanged
            server.publish(pose(frame))
            sent = {"type": "pose", **pose(frame)}
            for ws in clients:
                assert await recv_json(ws) == sent
        for frame in range(5, 40):  # a burst: in order, and the newest reaches everyone
            server.publish(pose(frame))
            await asyncio.sleep(0.002)
        for ws in clients:
            frames = await recv_until_frame(ws, 39)
            assert frames == sorted(set(frames))
        for ws in clients:
            await ws.close()

    asyncio.run(scenario())


def test_new_client_gets_the_latest_pose_first(server, pose):
    server.publish(pose(7))
    server.publish(pose(8))

    async def scenario():
        async with connect(ws_url(server)) as ws:
            assert (await recv_json(ws))["type"] == "hello"
            assert (await recv_json(ws))["frame"] == 8

    asyncio.run(scenario())


def test_stalled_client_delays_neither_publish_nor_others(server, pose, stalled_client):
    stalled_client(server.port)

    async def scenario():
        fast = [await connect(ws_url(server)) for _ in range(2)]
        for ws in fast:
            await recv_json(ws)  # hello
        await wait_until(lambda: server.client_count == 3)
        # 400 poses of 32 KB: far more than the stalled socket's buffers can take
        publish_seconds = 0.0
        for frame in range(400):
            start = time.perf_counter()
            server.publish(pose(frame, pad=32_000))
            publish_seconds += time.perf_counter() - start
            if frame % 20 == 19:
                await asyncio.sleep(0.01)  # let the fast clients read
        for ws in fast:  # the others still get everything up to the newest pose
            assert (await recv_until_frame(ws, 399, timeout=30.0))[-1] == 399
        # publish only encodes and hands over (a blocking publish would wait here forever)
        assert publish_seconds < 5.0, publish_seconds
        stats = server.client_stats()
        stuck = min(stats, key=lambda s: s["sent"])
        assert stuck["sent"] < 300  # it really stalled ...
        assert stuck["dropped"] > 50  # ... and stale poses were dropped, not queued
        assert stuck["buffered"] < 200_000  # one pose plus the library's write limit
        for ws in fast:
            await ws.close()

    asyncio.run(scenario())


def test_bad_client_messages_get_errors_and_the_server_keeps_serving(server, pose):
    bad = {
        "garbage{": "not_json",
        "[1, 2]": "not_object",
        '{"type": "subscribe"}': "unknown_type",
        '{"no": "type"}': "unknown_type",
        '{"type": "ping", "id": true}': "bad_field",
        '{"type": "ping", "extra": 1}': "bad_field",
        '{"type": "hello", "client": "' + "c" * 300 + '"}': "bad_field",
        json.dumps({"type": "ping", "id": "x" * (MAX_MESSAGE_BYTES + 10)}): "too_large",
    }

    async def scenario():
        async with connect(ws_url(server)) as ws, connect(ws_url(server)) as other:
            await recv_json(ws)
            await recv_json(other)
            for text, code in bad.items():
                await ws.send(text)
                reply = await recv_json(ws)
                assert reply["type"] == "error" and reply["error"] == code, (text[:40], reply)
            await ws.send(b"\x00\x01binary")
            assert (await recv_json(ws))["error"] == "binary"
            await ws.send(json.dumps({"type": "ping", "id": 5}))
            pong = await recv_json(ws)
            assert pong["type"] == "pong" and pong["id"] == 5
            # a frame over the library's limit closes that connection (1009), only that one
            await ws.send("x" * 100_000)
            with pytest.raises(ConnectionClosed) as closed:
                await recv_json(ws)
            assert closed.value.rcvd.code == 1009
            server.publish(pose(1))
            assert (await recv_json(other))["frame"] == 1
        async with connect(ws_url(server)) as again:
            assert (await recv_json(again))["type"] == "hello"

    asyncio.run(scenario())


def test_disconnected_clients_are_removed(server, pose):
    async def scenario():
        clients = [await connect(ws_url(server)) for _ in range(3)]
        for ws in clients:
            await recv_json(ws)
        await wait_until(lambda: server.client_count == 3)
        await clients[0].close()  # a clean close
        clients[1].transport.abort()  # a reset, no closing handshake
        await wait_until(lambda: server.client_count == 1)
        server.publish(pose(3))
        assert (await recv_json(clients[2]))["frame"] == 3
        await clients[2].close()
        await wait_until(lambda: server.client_count == 0)

    asyncio.run(scenario())


def test_close_disconnects_clients_with_going_away(pose):
    s = PoseServer(port=0)

    async def scenario():
        async with connect(ws_url(s)) as ws:
            await recv_json(ws)
            await asyncio.get_running_loop().run_in_executor(None, s.close)
            with pytest.raises(ConnectionClosed) as closed:
                await recv_json(ws)
            assert closed.value.rcvd.code == 1001

    asyncio.run(scenario())
    with pytest.raises(RuntimeError, match="closed"):
        s.publish(pose(0))
    s.close()  # twice is fine


def test_publish_checks_the_message(server, pose):
    with pytest.raises(ValueError, match="without direction, leds"):
        server.publish({"frame": 1, "t": 0.0, "ok": True, "reason": "ok", "tip": [1, 2, 3]})
    bad = pose(1)
    bad["tip"] = [float("nan"), 0.0, 0.0]
    with pytest.raises(ValueError, match="not JSON-serializable"):
        server.publish(bad)
    with pytest.raises(ValueError, match="must be a dict"):
        server.publish([1, 2])


def test_publish_from_many_threads(server, pose):
    async def scenario():
        async with connect(ws_url(server)) as ws:
            await recv_json(ws)
            threads = [
                threading.Thread(target=lambda k=k: [server.publish(pose(1000 * k + i))
                                                     for i in range(200)])
                for k in range(4)
            ]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            server.publish(pose(9999))
            frames = await recv_until_frame(ws, 9999)
            assert all(f % 1000 < 200 for f in frames[:-1])

    asyncio.run(scenario())


def test_loopback_addresses():
    for host in ("127.0.0.1", "127.0.0.2", "127.255.0.9", "::1", "localhost"):
        assert is_loopback(host), host
    for host in ("0.0.0.0", "", "::", "192.168.1.20", "10.0.0.1", "8.8.8.8"):
        assert not is_loopback(host), host


def test_token_comparison():
    assert token_matches("abc", "abc")
    assert not token_matches("abc", "abd")
    assert not token_matches("abc", None)
    assert not token_matches("abc", 123)


def test_non_loopback_host_requires_a_token():
    # refused before anything is bound, so no real interface is ever opened here
    for host in ("0.0.0.0", "192.168.1.20"):
        with pytest.raises(ValueError, match="requires a token"):
            PoseServer(host=host, port=0)
    with pytest.raises(ValueError, match="non-empty string"):
        PoseServer(host="0.0.0.0", port=0, token="")


def test_other_loopback_address_needs_no_token():
    s = PoseServer(host="127.0.0.2", port=0)
    try:
        async def scenario():
            async with connect(f"ws://127.0.0.2:{s.port}/ws") as ws:
                assert (await recv_json(ws))["type"] == "hello"

        asyncio.run(scenario())
    finally:
        s.close()


def test_token_is_checked(pose):
    s = PoseServer(port=0, token="s3cret-token")
    try:
        async def refused(url, first=None):
            async with connect(url) as ws:
                if first is not None:
                    await ws.send(first)
                reply = await recv_json(ws)
                assert reply == {"type": "error", "error": "unauthorized",
                                 "detail": reply["detail"]}
                with pytest.raises(ConnectionClosed) as closed:
                    await recv_json(ws)
                return closed.value.rcvd

        async def admitted(url, first=None):
            async with connect(url) as ws:
                if first is not None:
                    await ws.send(first)
                assert (await recv_json(ws))["type"] == "hello"
                await wait_until(lambda: s.client_count == 1)
                s.publish(pose(4))
                assert (await recv_json(ws))["frame"] == 4
            await wait_until(lambda: s.client_count == 0)

        async def scenario():
            base = ws_url(s)
            no = await refused(base, json.dumps({"type": "hello"}))
            assert (no.code, no.reason) == (1008, "token required")
            wrong = await refused(base + "?token=guess")
            assert (wrong.code, wrong.reason) == (1008, "invalid token")
            wrong = await refused(base, json.dumps({"type": "hello", "token": "guess"}))
            assert wrong.reason == "invalid token"
            not_hello = await refused(base, json.dumps({"type": "ping"}))
            assert not_hello.reason == "token required"
            assert s.client_count == 0
            await admitted(base + "?token=s3cret-token")
            await admitted(base, json.dumps({"type": "hello", "token": "s3cret-token"}))

        asyncio.run(scenario())
        assert s.url.endswith("/?token=s3cret-token")
    finally:
        s.close()


def test_busy_port_is_a_clear_error():
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    port = holder.getsockname()[1]
    try:
        with pytest.raises(ValueError, match=f"port {port} is busy"):
            PoseServer(port=port)
    finally:
        holder.close()


def test_static_files(server):
    base = f"http://127.0.0.1:{server.port}"
    with urllib.request.urlopen(base + "/") as r:
        assert r.headers["Content-Type"].startswith("text/html")
        page = r.read().decode()
    assert "viewer.js" in page and "importmap" in page
    for path in ("/viewer.js", "/vendor/three/three.module.js", "/vendor/three/three.core.js",
                 "/vendor/three/addons/controls/OrbitControls.js",
                 "/vendor/three/addons/webxr/ARButton.js"):
        with urllib.request.urlopen(base + path) as r:
            assert r.headers["Content-Type"].startswith("text/javascript"), path
            assert len(r.read()) > 1000, path
    with urllib.request.urlopen(base + "/vendor/three/LICENSE") as r:
        assert "MIT License" in r.read().decode()
    for path in ("/nothing", "/../pyproject.toml", "/%2e%2e/setup.py", "/static/index.html"):
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(base + path)
        e.value.close()
        assert e.value.code == 404, path


def test_tls_serves_https_and_wss(tmp_path, pose):
    if shutil.which("openssl") is None:
        pytest.skip("the TLS test makes its certificate with the openssl command, not found")
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1",
         "-keyout", str(key), "-out", str(cert), "-subj", "/CN=127.0.0.1",
         "-addext", "subjectAltName=IP:127.0.0.1"],
        check=True, capture_output=True,
    )
    server_ctx = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
    server_ctx.load_cert_chain(cert, key)
    client_ctx = ssl.create_default_context(cafile=str(cert))
    s = PoseServer(port=0, ssl=server_ctx)
    try:
        assert s.url.startswith("https://127.0.0.1:")
        with urllib.request.urlopen(s.url, context=client_ctx) as r:
            assert b"viewer.js" in r.read()

        async def scenario():
            async with connect(f"wss://127.0.0.1:{s.port}/ws", ssl=client_ctx) as ws:
                assert (await recv_json(ws))["type"] == "hello"
                s.publish(pose(2))
                assert (await recv_json(ws))["frame"] == 2

        asyncio.run(scenario())
    finally:
        s.close()


def test_pages_of_other_origins_are_refused(server):
    async def scenario():
        with pytest.raises(InvalidStatus) as refused:
            await connect(ws_url(server), origin="http://evil.example")
        assert refused.value.response.status_code == 403
        own = f"http://127.0.0.1:{server.port}"
        async with connect(ws_url(server), origin=own) as ws:  # the viewer's own page
            assert (await recv_json(ws))["type"] == "hello"

    asyncio.run(scenario())


def test_the_scene_goes_to_clients_in_hello():
    scene = viewer_scene()
    scene["up"] = [0.0, 0.0, -1.0]
    scene["arm"]["radius"] = 25.0
    s = PoseServer(port=0, scene=scene)
    try:
        async def scenario():
            async with connect(ws_url(s)) as ws:
                return (await recv_json(ws))["scene"]

        assert asyncio.run(scenario()) == scene
    finally:
        s.close()
    with pytest.raises(ValueError, match="scene: up"):
        PoseServer(port=0, scene={**viewer_scene(), "up": [0, 0, 0]})
