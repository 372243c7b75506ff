"""The stereo rig file and the shipped rig's geometry."""
import json

import numpy as np
import pytest

from jvtrack.stereo import rig


def test_rig_file_and_its_geometry(tmp_path):
    r = rig.default_rig()
    left, right, intr = rig.default_rig_geometry()
    built = rig.rig_from_poses(left, right, intr)
    np.testing.assert_allclose(r.R, built.R, atol=1e-12)
    np.testing.assert_allclose(r.T, built.T, atol=1e-9)
    assert abs(np.linalg.norm(r.T) - 300.0) < 1e-6  # the documented 300 mm baseline
    assert r.image_size == (1280, 720)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(rig.rig_to_dict(r)))
    assert rig.fingerprint(rig.load_rig(path)) == rig.fingerprint(r)
    mono = {"rms": 0.3, "K": np.eye(3).tolist(), "dist": [0, 0, 0, 0, 0]}
    path.write_text(json.dumps(mono))
    with pytest.raises(ValueError, match="not a stereo calibration"):
        rig.load_rig(path)
    bad = rig.rig_to_dict(r)
    bad["R"] = (2 * np.eye(3)).tolist()
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="not a rotation"):
        rig.load_rig(path)
    with pytest.raises(FileNotFoundError):
        rig.load_rig(tmp_path / "none.json")


def test_rig_file_round_trips_exactly(tmp_path):
    """K is written in float64 (the built rig's values are not float32 numbers)."""
    left, right, intr = rig.default_rig_geometry()
    built = rig.rig_from_poses(left, right, intr)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(rig.rig_to_dict(built)))
    back = rig.load_rig(path)
    np.testing.assert_array_equal(back.intrinsics, built.intrinsics)
    np.testing.assert_array_equal(back.R, built.R)
    np.testing.assert_array_equal(back.T, built.T)
    assert rig.fingerprint(back) == rig.fingerprint(built)
