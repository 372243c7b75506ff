"""The viewer in a real headless Chromium: poses from a replay arrive and move the scalpel, and a
page without the token is refused when the server requires one.

Needs Debian's Chromium at /usr/bin/chromium (Playwright drives it; its own browser downloads
cannot be fetched here). .ci/run installs it with:

    apt-get update && apt-get install -y chromium

WebGL runs on Chromium's software renderer (--disable-gpu).
"""

import json
import shutil
import threading
from pathlib import Path

import numpy as np
import pytest

from jvtrack.server import schema, serve_replay

CHROMIUM = Path("/usr/bin/chromium")
if not CHROMIUM.exists():
    pytest.skip(
        "the browser tests need Chromium at /usr/bin/chromium "
        "(apt-get update && apt-get install -y chromium)",
        allow_module_level=True,
    )
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (pip) is not installed")
cv2 = pytest.importorskip("cv2")

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
TOKEN = "class-token-42"
TIMEOUT_MS = 30_000


def write_circle(path, n=90, rate=30.0):
    """A traj.csv of the tip circling over the arm (30 Hz, smoothed tip columns included)."""
    rows = []
    for i in range(n):
        a = 2 * np.pi * i / n
        tip = np.array([250 + 70 * np.cos(a), -150 + 28 * np.sin(a), 30.0])
        center = tip + [0.0, -30.0, 85.0]
        row = {"frame": i, "ok": True, "reason": "ok", "t": i / rate}
        vals = {"tip": tip, "dir": (0.0, 0.33, -0.94), "smooth": tip + 0.5,
                "red": center + [35, 0, 0], "green": center + [-17, 30, 0],
                "blue": center + [-17, -30, 0]}
        for name, v in vals.items():
            for axis, x in zip("xyz", v):
                row[f"{name}_{axis}"] = float(x)
        rows.append(row)
    schema.write_trajectory(path, rows)
    return path


class Replay:
    """serve_replay in a background thread (looping) on a free port."""

    def __init__(self, path, token=None):
        self.stop, ready, self.servers = threading.Event(), threading.Event(), []
        self.thread = threading.Thread(
            target=serve_replay, args=(path,), daemon=True,
            kwargs=dict(port=0, token=token, stop=self.stop,
                        on_ready=lambda s: (self.servers.append(s), ready.set())),
        )
        self.thread.start()
        assert ready.wait(10), "the replay server did not start"
        self.base = f"http://127.0.0.1:{self.servers[0].port}/"

    def close(self):
        self.stop.set()
        self.thread.join(10)


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory):
    return write_circle(tmp_path_factory.mktemp("replay") / "traj.csv")


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    profile = tmp_path_factory.mktemp("chromium-profile")  # a fresh user-data-dir
    with sync_api.sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(profile), executable_path=str(CHROMIUM), args=ARGS, headless=True,
            viewport={"width": 800, "height": 600},
        )
        yield context
        context.close()
    shutil.rmtree(profile, ignore_errors=True)


def viewer_state(page):
    return page.evaluate("JSON.parse(JSON.stringify(window.jvtrackViewer))")


def test_poses_arrive_and_move_the_scalpel(browser, trajectory):
    replay = Replay(trajectory)
    page = browser.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(replay.base)
        page.wait_for_function("window.jvtrackViewer && window.jvtrackViewer.poses >= 5",
                               timeout=TIMEOUT_MS)
        first = viewer_state(page)
        page.wait_for_function(f"window.jvtrackViewer.poses >= {first['poses'] + 10}",
                               timeout=TIMEOUT_MS)
        page.wait_for_function("window.jvtrackViewer.renderedFrames >= 2", timeout=TIMEOUT_MS)
        later = viewer_state(page)
        shot = page.screenshot()
        # the three.js the page runs (through its import map) is the version package.json pins
        revision = page.evaluate("import('three').then((three) => three.REVISION)")
    finally:
        page.close()
        replay.close()
    assert not errors, errors
    assert later["status"] == "connected" and later["webgl"] and later["sceneLoaded"]
    pinned = json.loads((Path(__file__).parents[2] / "package.json").read_text())
    assert revision == pinned["dependencies"]["three"].split(".")[1]
    # the stream sends the smoothed tip (smooth_* columns) as tip: one of the file's
    sent = [m["tip"] for m in schema.read_trajectory(trajectory)]
    for state in (first, later):
        assert any(np.allclose(state["lastTip"], tip) for tip in sent)
        # the drawn tip sits where the pose put it
        np.testing.assert_allclose(state["scalpelPosition"], state["lastTip"], atol=1e-9)
        # and in the display: the table's center at the origin, its up (+Z) vertical (three's
        # +Y), its X along three's X, in metres (the default scene: center (250, -150, 0) mm)
        x, y, z = state["lastTip"]
        np.testing.assert_allclose(state["scalpelWorld"],
                                   [(x - 250) / 1e3, z / 1e3, -(y + 150) / 1e3], atol=1e-9)
    assert later["frame"] != first["frame"]
    assert np.linalg.norm(np.subtract(later["scalpelPosition"], first["scalpelPosition"])) > 1.0
    assert later["traceLength"] > first["traceLength"] or later["frame"] < first["frame"]
    # something was drawn: the canvas is not a flat background
    image = cv2.imdecode(np.frombuffer(shot, np.uint8), cv2.IMREAD_COLOR)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50


def test_page_without_the_token_is_refused(browser, trajectory):
    replay = Replay(trajectory, token=TOKEN)
    page = browser.new_page()
    try:
        for query, words in (("", "requires a token"), ("?token=guess", "token")):
            page.goto(replay.base + query)
            page.wait_for_function("window.jvtrackViewer && "
                                   "window.jvtrackViewer.status === 'refused'",
                                   timeout=TIMEOUT_MS)
            assert viewer_state(page)["poses"] == 0
            assert words in page.inner_text("#status")
        page.goto(replay.base + f"?token={TOKEN}")
        page.wait_for_function("window.jvtrackViewer && window.jvtrackViewer.poses >= 3",
                               timeout=TIMEOUT_MS)
        assert viewer_state(page)["status"] == "connected"
        # on a browser without WebXR AR, three's ARButton says so instead of offering AR
        assert page.inner_text("#ARButton") in ("AR NOT SUPPORTED", "START AR")
    finally:
        page.close()
        replay.close()
