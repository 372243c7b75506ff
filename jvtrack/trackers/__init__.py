"""Tracking methods. Each module ``jvtrack.trackers.<name>`` defines ``TRACKER`` (a
:class:`~jvtrack.trackers.driver.Tracker`); :func:`get_tracker` finds it by name, and passes a
:class:`~jvtrack.trackers.driver.Tracker` object (one of these or a user's own) through."""
from __future__ import annotations

import importlib

from jvtrack.trackers.driver import Tracker, track_batch, track_sequence

METHODS = ("color", "vote", "concept")


def get_tracker(method: str | Tracker) -> Tracker:
    """The :class:`Tracker` of ``method``: a name from :data:`METHODS`, or a :class:`Tracker`
    (returned as it is).

    Raises:
      ValueError: a name not in :data:`METHODS`.
      TypeError: ``method`` is neither a name nor a :class:`Tracker`.
    """
    if isinstance(method, Tracker):
        return method
    if not isinstance(method, str):
        raise TypeError(f"method must be a name from {', '.join(METHODS)} or a "
                        f"jvtrack.trackers.driver.Tracker, got {type(method).__name__}")
    if method not in METHODS:
        raise ValueError(f"unknown tracking method {method!r}; choose one of {', '.join(METHODS)} "
                         "or pass a jvtrack.trackers.driver.Tracker")
    return importlib.import_module(f"jvtrack.trackers.{method}").TRACKER


__all__ = ["METHODS", "Tracker", "get_tracker", "track_batch", "track_sequence"]
