"""The viewer's scene description."""

import copy

import numpy as np
import pytest

from jvtrack.server.scene import DEFAULT_SCENE, check_scene


def test_default_scene_is_the_simulators_table():
    table = pytest.importorskip("jvtrack.stereo.table", reason="jvtrack.stereo.table not built")
    layout = table.DEFAULT_LAYOUT
    np.testing.assert_allclose(np.asarray(DEFAULT_SCENE["fiducials"])[:, :2], layout.centers)
    assert DEFAULT_SCENE["marker_size"] == layout.size


def test_check_scene_names_the_bad_field():
    assert check_scene(DEFAULT_SCENE) == DEFAULT_SCENE
    for change, match in [
        (lambda s: s["fiducials"].pop(), "4 marker centers"),
        (lambda s: s.__setitem__("up", [0, 0, 0]), "up must be non-zero"),
        (lambda s: s["arm"].__setitem__("end", [1, 2]), "arm.end"),
        (lambda s: s["arm"].pop("radius"), "radius"),
        (lambda s: s.__setitem__("marker_size", -1), "positive"),
    ]:
        scene = copy.deepcopy(DEFAULT_SCENE)
        change(scene)
        with pytest.raises(ValueError, match=match):
            check_scene(scene)
