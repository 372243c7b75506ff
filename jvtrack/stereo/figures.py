"""Figures and the annotated video of a stereo run (matplotlib Figure + Agg, cv2 video)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from jvtrack.stereo import sources

LED_BGR = ((60, 60, 255), (60, 255, 60), (255, 120, 60))  # drawing colors of red, green, blue


def _save(fig, path):
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return Path(path)


def plot_tip_path(path, tip, truth, ok, *, smoothed=None, label="smoothed"):
    """Tip path (top view and height over time) against the truth; tips (T, 3) mm."""
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(truth[:, 0], truth[:, 1], "k-", lw=1, label="truth")
    ax.plot(tip[ok, 0], tip[ok, 1], ".", ms=3, color="tab:red", label="measured")
    if smoothed is not None:
        ax.plot(smoothed[:, 0], smoothed[:, 1], "-", lw=1, color="tab:blue", label=label)
    ax.set_xlabel("table x (mm)")
    ax.set_ylabel("table y (mm)")
    ax.set_aspect("equal")
    ax.legend(fontsize=8)
    ax.set_title("tip path, top view")
    ax = fig.add_subplot(1, 2, 2)
    frames = np.arange(len(tip))
    ax.plot(frames, truth[:, 2], "k-", lw=1, label="truth")
    ax.plot(frames[ok], tip[ok, 2], ".", ms=3, color="tab:red", label="measured")
    ax.set_xlabel("pair")
    ax.set_ylabel("tip height above the table (mm)")
    ax.legend(fontsize=8)
    ax.set_title("tip height")
    return _save(fig, path)


def plot_errors(path, tip_err, led_err, ok, hidden_frames):
    """Tip and LED errors (T,), (T, 3) mm per pair; failed pairs and hidden-LED pairs marked."""
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    frames = np.arange(len(tip_err))
    for f in frames[hidden_frames]:
        ax.axvspan(f - 0.5, f + 0.5, color="0.85", lw=0)
    ax.plot(frames, tip_err, "-", lw=1, color="k", label="tip")
    for k, name in enumerate(("red", "green", "blue")):
        ax.plot(frames, led_err[:, k], "-", lw=0.7, color=name, label=f"{name} LED")
    top = np.nanmax(tip_err) if np.any(np.isfinite(tip_err)) else 1.0
    ax.plot(frames[~ok], np.full((~ok).sum(), top * 1.05), "x", color="tab:red",
            label="failed pair")
    ax.set_xlabel("pair (grey: an LED hidden)")
    ax.set_ylabel("error (mm)")
    ax.legend(fontsize=8, ncol=5)
    ax.set_title("error against the simulator's truth")
    return _save(fig, path)


def annotated_pairs(lefts, rights, uv, ok, *, truth_uv=None, scale=0.5):
    """Side-by-side frames (left | right), downscaled, detections drawn as circles in the LED
    colors (truth as small crosses). lefts, rights: (T, H, W, 3) RGB; uv: (T, 2, 3, 2)."""
    for i in range(len(lefts)):
        halves = []
        for c, img in enumerate((lefts[i], rights[i])):
            bgr = cv2.cvtColor(cv2.resize(img, None, fx=scale, fy=scale,
                                          interpolation=cv2.INTER_AREA), cv2.COLOR_RGB2BGR)
            for k in range(3):
                if truth_uv is not None:
                    x, y = (truth_uv[i, c, k] * scale).round().astype(int)
                    cv2.drawMarker(bgr, (int(x), int(y)), (255, 255, 255), cv2.MARKER_CROSS, 6)
                if ok[i] and np.all(np.isfinite(uv[i, c, k])):
                    x, y = (uv[i, c, k] * scale).round().astype(int)
                    cv2.circle(bgr, (int(x), int(y)), 9, LED_BGR[k], 1, cv2.LINE_AA)
            cv2.putText(bgr, f"{'left' if c == 0 else 'right'} {i}", (8, 20),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.5, (200, 200, 200), 1, cv2.LINE_AA)
            halves.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        yield np.hstack(halves)


def write_pairs_video(path, lefts, rights, uv, ok, *, truth_uv=None, fps=30.0):
    """The annotated side-by-side video (mp4v)."""
    sources.write_video(path, annotated_pairs(lefts, rights, uv, ok, truth_uv=truth_uv), fps=fps)
    return Path(path)
