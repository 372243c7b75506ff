"""The live pose stream: a WebSocket server (the ``websockets`` library) in a background thread.

``PoseServer`` serves the viewer's files over plain HTTP at ``/`` (through websockets'
``process_request`` hook) and the pose stream at ``/ws``. The tracker calls ``publish(message)``
from any thread: the message is encoded once there and handed to the server's event loop with
``call_soon_threadsafe``, which never waits. In the loop, a pose is written to each client's
socket at once while that client keeps up (its write buffer under ``WRITE_LIMIT``, as
websockets' ``broadcast()`` writes); otherwise it waits in the client's one-pose slot for the
client's sending task, which awaits the socket. A client that reads slowly (or not at all) thus
only ever has one pose waiting, older ones are dropped, and neither the tracker nor the other
clients wait for it.
Clients that go away (close, reset, or stop answering the keepalive pings) are removed.

Off loopback a token is required: a client presents it as ``/ws?token=...`` or in its first
message ``{"type": "hello", "token": ...}`` (within ``AUTH_TIMEOUT_S``); a wrong or missing
token gets an ``unauthorized`` error and the close code 1008. A browser page from another
origin (its Origin header naming another host:port than the request's Host) is refused with
HTTP 403. ``jvtrack.server.schema`` holds every message's fields.
"""

from __future__ import annotations

import asyncio
import collections
import errno
import hmac
import ipaddress
import socket
import threading
import time
from urllib.parse import quote, urlsplit

from websockets.asyncio.server import broadcast, serve
from websockets.exceptions import ConnectionClosed

from jvtrack.server import schema, static_files
from jvtrack.server.scene import check_scene, viewer_scene

AUTH_TIMEOUT_S = 10.0  # time a client has to present its token in a first message
REPLY_BACKLOG = 16  # control replies (errors, pongs) kept for a client that does not read
PING_INTERVAL_S = 10.0  # keepalive: a client that does not answer a ping within
PING_TIMEOUT_S = 10.0  # this many seconds is disconnected
START_TIMEOUT_S = 10.0
WRITE_LIMIT = 32768  # bytes buffered for a client before its poses wait in its slot
CLOSE_TIMEOUT_S = 2.0  # a client's closing handshake, on close()


def is_loopback(host: str) -> bool:
    """Whether every address ``host`` names is a loopback address (127.0.0.0/8, ::1)."""
    if not host:
        return False  # "" binds every interface
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None)
    except socket.gaierror:
        return False
    return bool(infos) and all(
        ipaddress.ip_address(info[4][0].split("%", 1)[0]).is_loopback for info in infos
    )


def token_matches(expected: str, given: object) -> bool:
    """Constant-time comparison of a presented token with the server's."""
    if not isinstance(given, str):
        return False
    return hmac.compare_digest(expected.encode("utf-8"), given.encode("utf-8"))


class _Client:
    """One viewer: the newest pose not yet sent, pending replies and the task that sends."""

    __slots__ = ("ws", "latest", "replies", "wake", "idle", "dropped", "sent", "task")

    def __init__(self, ws):
        self.ws = ws
        self.latest = None  # str: newest pose JSON not yet sent, or None
        self.replies = collections.deque(maxlen=REPLY_BACKLOG)
        self.wake = asyncio.Event()
        self.idle = False  # the sending task waits for work (nothing of ours is in flight)
        self.dropped = 0  # poses replaced before they could be sent
        self.sent = 0
        self.task = None

    def offer(self, text):
        if (self.idle and not self.replies
                and self.ws.transport.get_write_buffer_size() < WRITE_LIMIT):
            # the socket keeps up: write now, as websockets' broadcast() does, without a
            # round through the sending task
            broadcast((self.ws,), text)
            self.sent += 1
            return
        if self.latest is not None:
            self.dropped += 1
        self.latest = text
        self.wake.set()

    def reply(self, text):
        self.replies.append(text)
        self.wake.set()

    async def send_forever(self):
        try:
            while True:
                self.idle = True
                await self.wake.wait()
                self.idle = False
                self.wake.clear()
                while self.replies:
                    await self.ws.send(self.replies.popleft())
                text, self.latest = self.latest, None
                if text is not None:
                    await self.ws.send(text)
                    self.sent += 1
        except ConnectionClosed:
            pass  # the receiving side (PoseServer._handle) removes the client


class PoseServer:
    """Serve the viewer at ``http://host:port/`` and poses at ``ws://host:port/ws``.

    Starts at construction in a daemon thread with its own asyncio loop. host: address to bind
    (loopback by default; anything else requires ``token``); port: TCP port (0 picks a free one,
    see ``.port``); token: the string clients must present, or None (loopback only); scene: the
    viewer's scene (``jvtrack.server.scene.viewer_scene()`` when None); ssl: an
    ``ssl.SSLContext`` with the server's certificate to serve https:// and wss:// instead (a
    headset's browser offers WebXR only to a secure page: https, or localhost). Raises
    ValueError for a busy port, a non-loopback host without a token, or a bad scene.
    """

    def __init__(self, host="127.0.0.1", port=8765, token=None, *, scene=None, ssl=None):
        if token is not None and (not isinstance(token, str) or not token):
            raise ValueError("token must be a non-empty string")
        if token is None and not is_loopback(host):
            raise ValueError(
                f"binding {host!r} (not a loopback address) requires a token that clients "
                "present; pass token=... (e.g. secrets.token_urlsafe(16))"
            )
        self.host = host
        self._token = token
        self._ssl = ssl
        self._hello = schema.encode_hello(
            check_scene(viewer_scene() if scene is None else scene)
        )
        self._static = static_files.load_static()
        self._clients: set[_Client] = set()
        self._last = None  # newest pose JSON, sent to a client when it joins
        self._closed = False
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(
            target=self._loop.run_forever, name=f"PoseServer:{port}", daemon=True
        )
        self._thread.start()
        start = asyncio.run_coroutine_threadsafe(self._start(host, port), self._loop)
        try:
            self._server = start.result(START_TIMEOUT_S)
        except OSError as e:
            self._stop_loop()
            if e.errno == errno.EADDRINUSE:
                raise ValueError(
                    f"port {port} is busy on {host}: another program is listening there; "
                    "choose another port"
                ) from None
            raise ValueError(f"cannot serve on {host}:{port}: {e.strerror or e}") from None
        except BaseException:
            self._stop_loop()
            raise
        self.port = self._server.sockets[0].getsockname()[1]

    @property
    def url(self) -> str:
        """The viewer's address (with the token, when one is required)."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        query = f"?token={quote(self._token, safe='')}" if self._token else ""
        return f"{'https' if self._ssl else 'http'}://{host}:{self.port}/{query}"

    @property
    def client_count(self) -> int:
        """Clients admitted (token checked) and still connected."""
        return len(self._clients)

    def client_stats(self) -> list[dict]:
        """Per admitted client: {"sent": poses sent, "dropped": poses replaced before they
        could be sent, "buffered": bytes waiting in its socket's write buffer}. Not from
        inside the server's own loop."""

        async def collect():
            return [
                {"sent": c.sent, "dropped": c.dropped,
                 "buffered": c.ws.transport.get_write_buffer_size()}
                for c in self._clients
            ]

        return asyncio.run_coroutine_threadsafe(collect(), self._loop).result(START_TIMEOUT_S)

    def publish(self, message: dict) -> None:
        """Send a pose to every client, without waiting for any of them. Thread-safe.

        message: a pose dict (``jvtrack.server.schema.pose_message``), encoded here by
        ``schema.encode_pose``. Raises its ValueError for a message that is not one, and
        RuntimeError after ``close()``.
        """
        if self._closed:
            raise RuntimeError("publish on a closed PoseServer")
        text = schema.encode_pose(message)
        self._loop.call_soon_threadsafe(self._fan_out, text)

    def close(self) -> None:
        """Disconnect every client (close code 1001), stop serving and end the thread."""
        if self._closed:
            return
        self._closed = True
        try:
            asyncio.run_coroutine_threadsafe(self._shutdown(), self._loop).result(
                4 * CLOSE_TIMEOUT_S
            )
        finally:
            self._stop_loop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---- inside the event loop ----

    async def _start(self, host, port):
        return await serve(
            self._handle,
            host,
            port,
            process_request=self._process_request,
            compression=None,  # permessage-deflate would compress every pose once per client
            max_size=schema.FRAME_LIMIT_BYTES,
            ping_interval=PING_INTERVAL_S,
            ping_timeout=PING_TIMEOUT_S,
            close_timeout=CLOSE_TIMEOUT_S,
            write_limit=WRITE_LIMIT,
            ssl=self._ssl,
        )

    async def _shutdown(self):
        self._server.close()  # closing handshakes with 1001, then waits for the handlers
        try:
            await asyncio.wait_for(self._server.wait_closed(), CLOSE_TIMEOUT_S)
        except asyncio.TimeoutError:
            # clients that do not finish a closing handshake (stalled, or an HTTP client that
            # keeps its socket open): drop their connections, then stop without them
            for connection in list(getattr(self._server, "all_connections", ())):
                connection.transport.abort()
            try:
                await asyncio.wait_for(self._server.wait_closed(), CLOSE_TIMEOUT_S)
            except asyncio.TimeoutError:
                pass

    def _stop_loop(self):
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(START_TIMEOUT_S)
        if not self._thread.is_alive():
            self._loop.close()

    def _fan_out(self, text):
        self._last = text
        for client in self._clients:
            client.offer(text)

    def _process_request(self, connection, request):
        path = request.path.split("?", 1)[0]
        if path == "/ws":
            # a browser names the page that opens the socket: only this server's own pages may
            # (another site open in the same browser must not read the stream)
            origin = request.headers.get("Origin")
            if origin is not None and urlsplit(origin).netloc.lower() != (
                request.headers.get("Host", "").lower()
            ):
                return connection.respond(403, "cross-origin WebSocket refused\n")
            return None  # go on with the WebSocket handshake
        response = static_files.file_response(self._static, path)
        return response if response is not None else connection.respond(404, "not found\n")

    async def _admit(self, ws) -> bool:
        """Check the client's token (from the URL or a first hello message)."""
        if self._token is None:
            return True
        given = schema.query_token(ws.request.path)
        if given is None:
            try:
                first = await asyncio.wait_for(ws.recv(), AUTH_TIMEOUT_S)
                msg = schema.parse_client_message(first)
                given = msg.get("token") if msg["type"] == "hello" else None
            except asyncio.TimeoutError:
                given = None
            except schema.ClientMessageError as e:
                await ws.send(schema.encode_error(e.code, str(e)))
                given = None
        if token_matches(self._token, given):
            return True
        await ws.send(
            schema.encode_error(
                "unauthorized", "this server requires a token: open the viewer as /?token=..."
            )
        )
        await ws.close(1008, "token required" if given is None else "invalid token")
        return False

    async def _handle(self, ws):
        try:
            if not await self._admit(ws):
                return
        except ConnectionClosed:
            return
        client = _Client(ws)
        client.reply(self._hello)
        if self._last is not None:
            client.offer(self._last)
        client.task = asyncio.create_task(client.send_forever())
        self._clients.add(client)
        try:
            async for raw in ws:
                client.reply(self._answer(raw))
        except ConnectionClosed:
            pass
        finally:
            self._clients.discard(client)
            client.task.cancel()

    def _answer(self, raw) -> str:
        try:
            msg = schema.parse_client_message(raw)
        except schema.ClientMessageError as e:
            return schema.encode_error(e.code, str(e))
        if msg["type"] == "ping":
            return schema.encode_pong(msg.get("id"), time.time())
        return self._hello
