"""What a viewer may send to the pose server, and how the server checks it.

Every server -> client message is one JSON object with a ``type``: ``"pose"`` (the stream),
``"hello"`` (sent once a client is admitted), ``"pong"`` and ``"error"``. A client may send:

- ``{"type": "hello", "token": str, "client": str}`` (both optional): presents the token when it
  was not in the URL (``/ws?token=...``); answered by a ``hello``.
- ``{"type": "ping", "id": int | str}`` (id optional): answered by ``{"type": "pong", "id",
  "server_time"}`` (seconds since the epoch), so a viewer can measure its round trip.

Nothing else. A message longer than ``MAX_MESSAGE_BYTES``, not JSON, not an object, of another
type or with other fields gets ``{"type": "error", "error": <code>, "detail": <text>}`` and the
connection stays open; frames over ``FRAME_LIMIT_BYTES`` are refused by the WebSocket library
itself, which closes that connection with code 1009 before reading them into memory.
"""

from __future__ import annotations

import hmac
import json
from urllib.parse import parse_qs, urlsplit

MAX_MESSAGE_BYTES = 4096  # the longest client message answered (UTF-8 bytes)
FRAME_LIMIT_BYTES = 65536  # the longest frame read at all (the library closes with 1009)
MAX_STRING = 256  # the longest string field
SCHEMA = {  # type -> {field: allowed python types}; every field is optional
    "hello": {"token": (str,), "client": (str,)},
    "ping": {"id": (int, str)},
}


class ClientMessageError(ValueError):
    """A client message the server refuses: ``code`` (a short name) and the message (detail)."""

    def __init__(self, code: str, detail: str):
        super().__init__(detail)
        self.code = code


def parse_client_message(raw: str | bytes) -> dict:
    """Validate one client message against ``SCHEMA``; returns the decoded dict.

    raw: the WebSocket message (str for a text frame, bytes for a binary one). Raises
    ClientMessageError (code "binary", "too_large", "not_json", "not_object", "unknown_type" or
    "bad_field").
    """
    if isinstance(raw, (bytes, bytearray, memoryview)):
        raise ClientMessageError("binary", "binary messages are not accepted; send JSON text")
    size = len(raw.encode("utf-8", "surrogatepass"))
    if size > MAX_MESSAGE_BYTES:
        raise ClientMessageError(
            "too_large", f"message of {size} bytes, the limit is {MAX_MESSAGE_BYTES}"
        )
    try:
        msg = json.loads(raw)
    except ValueError as e:
        raise ClientMessageError("not_json", f"not JSON: {e}") from None
    if not isinstance(msg, dict):
        raise ClientMessageError("not_object", "a message must be a JSON object")
    kind = msg.get("type")
    if not isinstance(kind, str) or kind not in SCHEMA:
        raise ClientMessageError(
            "unknown_type", f"'type' must be one of {', '.join(sorted(SCHEMA))}, got {kind!r}"
        )
    fields = SCHEMA[kind]
    for key, value in msg.items():
        if key == "type":
            continue
        if key not in fields:
            raise ClientMessageError("bad_field", f"{kind}: unexpected field {key!r}")
        # bool is an int subclass in Python; JSON true/false is never a valid id
        if isinstance(value, bool) or not isinstance(value, fields[key]):
            raise ClientMessageError("bad_field", f"{kind}: field {key!r} has the wrong type")
        if isinstance(value, str) and len(value) > MAX_STRING:
            raise ClientMessageError(
                "bad_field", f"{kind}: field {key!r} is longer than {MAX_STRING} characters"
            )
    return msg


def error_reply(code: str, detail: str) -> str:
    """The JSON text of an error message to a client."""
    return json.dumps({"type": "error", "error": code, "detail": detail})


def query_token(path: str) -> str | None:
    """The ``token`` query parameter of a request path (``/ws?token=...``), or None."""
    values = parse_qs(urlsplit(path).query).get("token")
    return values[0] if values else None


def token_matches(expected: str, given: object) -> bool:
    """Constant-time comparison of a presented token with the server's."""
    if not isinstance(given, str):
        return False
    return hmac.compare_digest(expected.encode("utf-8"), given.encode("utf-8"))
