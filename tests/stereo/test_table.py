"""Registration to the table (7.3.1), the table file and rigid transforms."""
import jax
import numpy as np
import pytest

from jvtrack.calibration import rotation
from jvtrack.stereo import rig, table


def test_registration_recovers_the_true_pose(registration, true_table_left, scene):
    assert registration.left.rms < 0.5 and registration.right.rms < 0.5
    pts = np.array([[0.0, 0.0, 850.0], [150.0, 80.0, 900.0]])  # left-camera points
    err = table.apply(registration.T_table_left, pts) - table.apply(true_table_left, pts)
    assert np.abs(err).max() < 0.3
    assert registration.stereo_rotation_deg < 0.3
    assert registration.calibration == rig.fingerprint(scene.rig)


def test_table_file_round_trip_and_other_calibration(tmp_path, registration, scene):
    path = tmp_path / "table.json"
    table.save(path, registration)
    np.testing.assert_allclose(table.load_transform(path, scene.rig), registration.T_table_left)
    other = scene.rig._replace(T=scene.rig.T * 1.01)
    with pytest.raises(ValueError, match="another calibration"):
        table.load_transform(path, other)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match="not a table registration"):
        table.load_transform(tmp_path / "bad.json", scene.rig)


def test_fiducials_missing():
    with pytest.raises(ValueError, match="not found"):
        table.detect_fiducials(np.full((120, 160, 3), 90, np.uint8))


def test_fit_transform_display_and_arm():
    rng = np.random.default_rng(0)
    src = rng.uniform(-100, 100, (6, 3))
    with jax.enable_x64(True):
        r = np.asarray(rotation.rodrigues_to_matrix(np.array([0.2, -0.4, 1.1])))
    dst = 0.001 * src @ r.T + [0.3, -0.2, 1.5]  # a display in metres
    fit = table.fit_transform(src, dst, with_scale=True)
    assert abs(fit.scale - 0.001) < 1e-9 and fit.rms < 1e-9
    np.testing.assert_allclose(table.apply(fit.matrix, src), dst, atol=1e-9)
    with pytest.raises(ValueError, match="at least 3"):
        table.fit_transform(src[:2], dst[:2])
