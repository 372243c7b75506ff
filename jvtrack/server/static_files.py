"""The viewer's files (jvtrack/server/static/, shipped as package data), answered as HTTP.

Only files that exist in the package at start-up are served: the URL table is built by walking
the folder once, so no request path can reach outside it. ``/`` is ``index.html``. three.js
(``static/vendor/three/``) is written by ``scripts/vendor_three.py`` from the tarball that
``package-lock.json`` pins, its integrity checked; ``static/vendor/three/MANIFEST.json`` records
the version, the integrity and each file's source and SHA-256.
"""

from __future__ import annotations

import importlib.resources
from http import HTTPStatus

from websockets.datastructures import Headers
from websockets.http11 import Response

CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",  # ES modules load only with a JavaScript type
    ".css": "text/css; charset=utf-8",
    ".json": "application/json",
}
TEXT = "text/plain; charset=utf-8"  # LICENSE and anything else


def _walk(folder, prefix):
    for entry in folder.iterdir():
        url = f"{prefix}/{entry.name}"
        if entry.is_dir():
            yield from _walk(entry, url)
        elif entry.is_file():
            yield url, entry


def load_static() -> dict[str, tuple[str, bytes]]:
    """URL path -> (content type, body) for every file under the package's static folder."""
    root = importlib.resources.files("jvtrack.server") / "static"
    table = {}
    for url, entry in _walk(root, ""):
        suffix = "." + entry.name.rsplit(".", 1)[1] if "." in entry.name else ""
        table[url] = (CONTENT_TYPES.get(suffix, TEXT), entry.read_bytes())
    if "/index.html" not in table:
        raise FileNotFoundError(f"the viewer's index.html is missing from {root}")
    table["/"] = table["/index.html"]
    return table


def file_response(table, path: str) -> Response | None:
    """The response for a URL path (query ignored): 200 with the file, or None when unknown."""
    hit = table.get(path.split("?", 1)[0])
    if hit is None:
        return None
    content_type, body = hit
    headers = Headers(
        [
            ("Content-Type", content_type),
            ("Content-Length", str(len(body))),
            ("Cache-Control", "no-cache"),
            ("X-Content-Type-Options", "nosniff"),
        ]
    )
    return Response(HTTPStatus.OK.value, HTTPStatus.OK.phrase, headers, body)
