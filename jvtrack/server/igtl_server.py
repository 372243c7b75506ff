"""The tip pose over OpenIGTLink, for navigation software (3D Slicer's OpenIGTLinkIF, PLUS,
MITK, CustusX), which receives optical trackers' tool poses as TRANSFORM messages.

``IGTLServer(host, port)`` listens on TCP (loopback and the protocol's standard port 18944 by
default) in daemon threads, one per client, any number of clients; ``publish(message)`` takes
a pose message (``schema.pose_message``: the one the WebSocket stream sends, live or from a
replay) and queues, for every client, these messages (packed by ``pyigtl``; header version 1,
big-endian float32 on the wire):

- TRANSFORM ``{tool}TipTo{reference}`` (``ScalpelTipToTable``): the 4 x 4 pose of the tip
  frame in the reference frame, rotation = the holder frame (``jvtrack.stereo.tip.
  holder_frame``: z = T / |T| of (7.6), x towards the red LED), translation = the message's tip
  (the smoothed one when the stream is smoothed), in the calibration's unit (mm). Sent for
  tracked poses only: a navigation program keeps showing the last pose it received, and reads
  the status message for whether it is current.
- POINT ``{tool}Leds``: the red, green and blue LEDs (named and colored so), tracked poses only.
- STRING ``{tool}Status``: the pose's reason name (``ok``, ``missing``, ...; ``jvtrack.stereo.
  reasons``), every pose. (OpenIGTLink's STATUS type is not in pyigtl.)

A client that falls ``queue`` poses behind loses the oldest (counted per client, like the
WebSocket server's latest-state rule, but bounded rather than latest-only, so that a client
that keeps up receives every pose in order). Bytes a client sends are read and dropped: the
server only streams. OpenIGTLink has no authentication, so binding anything but a loopback
address is the caller's explicit choice.
"""

from __future__ import annotations

import collections
import select
import socket
import socketserver
import threading

import jax
import numpy as np
import pyigtl

from jvtrack.server import schema
from jvtrack.stereo import tip as tip_geometry

DEFAULT_PORT = 18944  # the port IANA assigned to OpenIGTLink
LED_RGBA = ((255, 0, 0, 255), (0, 255, 0, 255), (0, 0, 255, 255))
POLL_S = 0.05  # how often an idle client's thread looks at its socket
# compiled once: op by op, holder_frame's jnp calls cost ~1.8 ms per pose on the tracker's
# thread (benchmarks/capture_latency.py)
_holder_frame = jax.jit(tip_geometry.holder_frame)


def pose_matrix(message: dict) -> np.ndarray:
    """(4, 4) float64 tip pose of a tracked pose message: rotation = the holder frame from its
    LEDs, translation = its tip. Raises ValueError for a pose that is not ok."""
    if not message["ok"]:
        raise ValueError(f"frame {message['frame']}: no pose (not tracked)")
    leds = np.array([message["leds"][c] for c in schema.COLORS], np.float64)
    rot, _ = _holder_frame(leds)
    m = np.eye(4)
    m[:3, :3] = np.asarray(rot, np.float64)
    m[:3, 3] = message["tip"]
    return m


def pose_messages(message: dict, *, tool="Scalpel", reference="Table") -> list:
    """The pyigtl messages of one pose message (module docstring), in sending order."""
    status = pyigtl.StringMessage(message["reason"], device_name=f"{tool}Status")
    if not message["ok"]:
        return [status]
    leds = np.array([message["leds"][c] for c in schema.COLORS], np.float32)
    return [
        pyigtl.TransformMessage(pose_matrix(message), device_name=f"{tool}TipTo{reference}"),
        pyigtl.PointMessage(leds, names=list(schema.COLORS), rgba_colors=list(LED_RGBA),
                            device_name=f"{tool}Leds"),
        status,
    ]


class _Client:
    """One connection's queue of packed poses (bytes), filled by publish, drained by its
    thread."""

    def __init__(self, maxlen):
        self.pending = collections.deque(maxlen=maxlen)
        self.ready = threading.Condition()
        self.sent = 0
        self.dropped = 0

    def offer(self, data: bytes):
        with self.ready:
            if len(self.pending) == self.pending.maxlen:
                self.dropped += 1
            self.pending.append(data)
            self.ready.notify()

    def take(self, timeout):
        with self.ready:
            if not self.pending:
                self.ready.wait(timeout)
            items = list(self.pending)
            self.pending.clear()
        return items


class _Handler(socketserver.BaseRequestHandler):
    def handle(self):
        owner: IGTLServer = self.server.owner
        client = owner._join()
        sock = self.request
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            while not owner._closed:
                for data in client.take(POLL_S):
                    sock.sendall(data)
                    client.sent += 1
                readable, _, _ = select.select([sock], [], [], 0)
                if readable and not sock.recv(65536):
                    return  # the client closed the connection
        except OSError:
            return
        finally:
            owner._leave(client)


class _TCPServer(socketserver.ThreadingTCPServer):
    daemon_threads = True
    allow_reuse_address = True


class IGTLServer:
    """Serve poses as OpenIGTLink messages at ``host:port`` (module docstring).

    host: address to bind (loopback by default); port: TCP port (18944, the standard; 0 picks
    a free one, see ``.port``); tool, reference: the device names' parts (``ScalpelTipToTable``;
    reference ``Camera`` when poses are in the left camera's frame); queue: poses a client
    may fall behind before it loses the oldest. Starts at construction; ``close()`` (or the
    context manager) stops it. Raises ValueError for a busy port or a bad name.
    """

    def __init__(self, host="127.0.0.1", port=DEFAULT_PORT, *, tool="Scalpel",
                 reference="Table", queue=256):
        for label, name in (("tool", tool), ("reference", reference)):
            if not name or not name.isascii() or not name.isalnum():
                raise ValueError(f"{label} must be a non-empty ASCII alphanumeric name, got "
                                 f"{name!r}")
        if len(f"{tool}TipTo{reference}") > 20:
            raise ValueError(f"device name {tool}TipTo{reference} is longer than the 20 "
                             "characters OpenIGTLink allows")
        if queue < 1:
            raise ValueError(f"queue must be at least 1, got {queue}")
        self.host = host
        self.tool = tool
        self.reference = reference
        self._queue = queue
        self._clients: set[_Client] = set()
        self._lock = threading.Lock()
        self._closed = False
        try:
            self._server = _TCPServer((host, port), _Handler)
        except OSError as e:
            raise ValueError(f"cannot serve OpenIGTLink on {host}:{port}: "
                             f"{e.strerror or e}") from None
        self._server.owner = self
        self.port = self._server.server_address[1]
        _holder_frame(np.eye(3))  # compiled now, not on the first pose (a stall of the stream)
        self._thread = threading.Thread(target=self._server.serve_forever,
                                        kwargs={"poll_interval": POLL_S},
                                        name=f"IGTLServer:{self.port}", daemon=True)
        self._thread.start()

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    @property
    def client_count(self) -> int:
        with self._lock:
            return len(self._clients)

    def client_stats(self) -> list[dict]:
        """Per connected client: {"sent": poses' messages sent, "dropped": poses lost}."""
        with self._lock:
            return [{"sent": c.sent, "dropped": c.dropped} for c in self._clients]

    def publish(self, message: dict) -> None:
        """Queue one pose message (``schema.pose_message``) for every client. Thread-safe."""
        data = b"".join(m.pack() for m in pose_messages(message, tool=self.tool,
                                                        reference=self.reference))
        with self._lock:
            clients = list(self._clients)
        for c in clients:
            c.offer(data)

    def _join(self):
        client = _Client(self._queue)
        with self._lock:
            self._clients.add(client)
        return client

    def _leave(self, client):
        with self._lock:
            self._clients.discard(client)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._server.shutdown()
        self._server.server_close()
        self._thread.join()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
