"""The viewer's scene: derived from a fiducial layout (jvtrack.stereo.table) and the simulator's
arm, and checked field by field."""

import numpy as np
import pytest

from jvtrack.server.scene import check_scene, viewer_scene
from jvtrack.stereo import simulate, table


def test_scene_follows_the_layout_and_the_arm():
    layout = table.FiducialLayout(ids=(4, 5, 6, 7), size=45.0,
                                  centers=np.array([[0.0, 0.0], [420.0, 0.0], [420.0, -260.0],
                                                    [0.0, -260.0]]))
    arm = simulate.Arm(axis_y=-130.0, radius=32.0, x_start=60.0, x_end=350.0)
    scene = viewer_scene(layout=layout, arm=arm)
    np.testing.assert_array_equal(np.asarray(scene["fiducials"]),
                                  np.c_[layout.centers, np.zeros(4)])  # on the table, in order
    assert scene["marker_size"] == 45.0 and scene["up"] == list(table.UP)
    assert scene["arm"] == {"start": [60.0, -130.0, 0.0], "end": [350.0, -130.0, 0.0],
                            "radius": 32.0}
    assert check_scene(scene) == scene  # what the server sends as it is


def test_default_scene_is_the_simulators_table_and_arm():
    scene = viewer_scene()
    layout = table.DEFAULT_LAYOUT
    np.testing.assert_array_equal(np.asarray(scene["fiducials"])[:, :2], layout.centers)
    assert scene["marker_size"] == layout.size
    # the drawn arm is the surface the simulator's tip traces: a half-cylinder of the scene's
    # radius over the segment start-end, nothing beyond its ends
    start, end, radius = scene["arm"]["start"], scene["arm"]["end"], scene["arm"]["radius"]
    x = np.linspace(start[0], end[0], 7)
    np.testing.assert_allclose(simulate.arm_height(x, np.full(7, start[1])), radius)
    off = [start[0] - 1.0, end[0] + 1.0]
    np.testing.assert_array_equal(simulate.arm_height(off, [start[1]] * 2), 0.0)
    np.testing.assert_array_equal(simulate.arm_height(x, np.full(7, start[1] + radius)), 0.0)
    _, tips, _ = simulate.tracing_path(n=60)
    assert (tips[:, 0] > start[0]).all() and (tips[:, 0] < end[0]).all()


def test_check_scene_names_the_bad_field():
    for change, match in [
        (lambda s: s["fiducials"].pop(), "4 marker centers"),
        (lambda s: s.__setitem__("up", [0, 0, 0]), "up must be non-zero"),
        (lambda s: s["arm"].__setitem__("end", [1, 2]), "arm.end"),
        (lambda s: s["arm"].pop("radius"), "radius"),
        (lambda s: s.__setitem__("marker_size", -1), "positive"),
    ]:
        scene = viewer_scene()
        change(scene)
        with pytest.raises(ValueError, match=match):
            check_scene(scene)
