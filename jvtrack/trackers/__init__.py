"""Tracking methods. Each module ``jvtrack.trackers.<name>`` defines ``TRACKER`` (a
:class:`~jvtrack.trackers.driver.Tracker`); :func:`get_tracker` finds it by name."""
from __future__ import annotations

import importlib

from jvtrack.trackers.driver import Tracker, track_batch, track_sequence

METHODS = ("color", "vote", "concept")


def get_tracker(method: str) -> Tracker:
    """The :class:`Tracker` for ``method`` (one of :data:`METHODS`)."""
    if method not in METHODS:
        raise ValueError(f"unknown tracking method {method!r}; choose one of {', '.join(METHODS)}")
    return importlib.import_module(f"jvtrack.trackers.{method}").TRACKER


__all__ = ["METHODS", "Tracker", "get_tracker", "track_batch", "track_sequence"]
