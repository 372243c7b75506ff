"""The live pose stream (WebSocket at /ws) and the AR viewer served at / (three.js, WebXR).

``PoseServer(host, port, token)`` serves in a background thread; ``publish(message)`` sends a
pose to every viewer without waiting; ``serve_replay(csv_path)`` streams a recorded traj.csv.
``schema`` is the stream's wire format (traj.csv, the messages both ways); ``scene`` the
viewer's table and arm. The server sits above the stereo pipeline (``jvtrack.stereo``), which
never imports it.
"""

from jvtrack.server.pose_server import PoseServer
from jvtrack.server.replay import serve_replay

__all__ = ["PoseServer", "serve_replay"]
