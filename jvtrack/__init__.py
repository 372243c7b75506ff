"""jvtrack: visual object tracking and stereo 3D tracking in pure, jit-compiled JAX.

``jvtrack.track`` tracks one sequence (``jvtrack.track_outputs``: with the per-frame score,
lost flag and status), ``jvtrack.Tracker`` one frame at a time (``init(frame, box)``, ``ok, box
= update(frame)``), ``jvtrack.track_many`` several side by side, and ``jvtrack.sweep`` runs a
grid of tracker parameters over sequences, each setting as ``jvtrack.track`` runs it. Each
takes ``method=`` as a name (``"color"``, ``"vote"``, ``"concept"``) or a
:class:`jvtrack.trackers.driver.Tracker`.
"""
from jvtrack.api import track, track_many, track_outputs
from jvtrack.online import Tracker
from jvtrack.sweeps import sweep

__all__ = ["Tracker", "sweep", "track", "track_many", "track_outputs"]
__version__ = "0.1.0"
