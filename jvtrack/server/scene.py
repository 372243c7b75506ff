"""The viewer's scene: where the fiducials, the table and the virtual arm are, in the table frame.

The server sends it in its ``hello`` message; the viewer builds the table, the four markers and
the arm from it and maps the table frame to the display (the ``up`` vector, the table normal
towards the cameras, becomes the display's vertical). Lengths in mm, in the table frame of
7.3.1 as ``jvtrack.stereo.table`` defines it: origin at the center of the top-left marker, X
towards the top-right marker, Z up out of the table, Y = Z x X (the bottom markers at y < 0).
``viewer_scene`` builds it from a fiducial layout (``jvtrack.stereo.table.FiducialLayout``) and
an arm (``jvtrack.stereo.simulate.Arm``); by default the simulator's table and arm.
"""

from __future__ import annotations

import math

from jvtrack.stereo import simulate, table


def viewer_scene(*, layout: table.FiducialLayout = table.DEFAULT_LAYOUT,
                 arm: simulate.Arm = simulate.DEFAULT_ARM) -> dict:
    """The scene of a fiducial layout and an arm, as ``check_scene`` returns it (floats).

    fiducials: the layout's marker centers on the table (z = 0), in the layout's order
    (top-left, top-right, bottom-right, bottom-left); marker_size: its marker side; up: the
    table's normal ``table.UP``; arm: the axis of the half-cylinder on the table from x_start to
    x_end at axis_y, and its radius (the viewer draws a hand beyond the end).
    """
    return {
        "unit": "mm",
        "fiducials": [[float(x), float(y), 0.0] for x, y in layout.centers],
        "marker_size": float(layout.size),
        "up": [float(v) for v in table.UP],
        "arm": {
            "start": [float(arm.x_start), float(arm.axis_y), 0.0],
            "end": [float(arm.x_end), float(arm.axis_y), 0.0],
            "radius": float(arm.radius),
        },
    }


def _vector(value, where):
    if not (isinstance(value, (list, tuple)) and len(value) == 3):
        raise ValueError(f"scene: {where} must be a list of 3 numbers")
    out = [float(v) for v in value]
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"scene: {where} must be finite")
    return out


def check_scene(scene: dict) -> dict:
    """A scene dict as the viewer reads it (floats), or ValueError naming the bad field.

    scene: {"unit": str, "fiducials": 4 x [x, y, z], "marker_size": float, "up": [x, y, z]
    (non-zero), "arm": {"start": [x, y, z], "end": [x, y, z], "radius": float}}.
    """
    try:
        fiducials = scene["fiducials"]
        arm = scene["arm"]
        if len(fiducials) != 4:
            raise ValueError("scene: fiducials must hold 4 marker centers")
        out = {
            "unit": str(scene["unit"]),
            "fiducials": [_vector(f, f"fiducials[{i}]") for i, f in enumerate(fiducials)],
            "marker_size": float(scene["marker_size"]),
            "up": _vector(scene["up"], "up"),
            "arm": {
                "start": _vector(arm["start"], "arm.start"),
                "end": _vector(arm["end"], "arm.end"),
                "radius": float(arm["radius"]),
            },
        }
    except (KeyError, TypeError) as e:
        raise ValueError(f"scene: missing or malformed field {e}") from None
    if math.hypot(*out["up"]) == 0.0:
        raise ValueError("scene: up must be non-zero")
    if not (out["marker_size"] > 0 and out["arm"]["radius"] > 0):
        raise ValueError("scene: marker_size and arm.radius must be positive")
    return out
