"""Helpers for the server tests: pose messages, a server on a free port, a client that stalls."""

import base64
import os
import socket

import pytest

from jvtrack.server import PoseServer
from jvtrack.server.schema import pose_message


def _pose(frame, *, pad=None):
    """A tracked pose at frame ``frame`` (tip moving along x); ``pad``: extra bytes of payload."""
    tip = [100.0 + frame, -150.0, 30.0]
    leds = {"red": [135.0 + frame, -180.0, 110.0], "green": [83.0 + frame, -150.0, 110.0],
            "blue": [83.0 + frame, -210.0, 110.0]}
    msg = pose_message(frame, frame / 30.0, True, "ok", tip, [0.0, 0.33, -0.94], leds)
    if pad:
        msg["pad"] = "x" * pad
    return msg


@pytest.fixture
def server():
    s = PoseServer(port=0)
    yield s
    s.close()


def _stalled_client(port, path="/ws"):
    """A WebSocket client that completes the handshake and then never reads (a small receive
    buffer, so the server's socket fills quickly). Returns the socket; close it when done."""
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall(
        (f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
         f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n")
        .encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        chunk = s.recv(1)
        assert chunk, "server closed the connection during the handshake"
        head += chunk
    assert head.startswith(b"HTTP/1.1 101"), head
    return s


@pytest.fixture
def pose():
    """pose(frame, *, pad=None) -> a pose message dict."""
    return _pose


@pytest.fixture
def stalled_client():
    """stalled_client(port) -> a connected socket that never reads (closed after the test)."""
    sockets = []

    def make(port, path="/ws"):
        sockets.append(_stalled_client(port, path))
        return sockets[-1]

    yield make
    for s in sockets:
        s.close()
