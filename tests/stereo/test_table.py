"""Registration to the table (7.3.1), the table file and rigid transforms."""
import cv2
import jax
import numpy as np
import pytest

from jvtrack.calibration import camera, rotation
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


def test_edge_refinement_of_no_marker():
    intr = np.array([500.0, 500.0, 80.0, 60.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    square = np.array([[[40.0, 30.0], [80.0, 30.0], [80.0, 70.0], [40.0, 70.0]]])
    with pytest.raises(ValueError, match="no edge"):
        table.refine_corners(np.full((120, 160, 3), 90, np.uint8), square, intr)
    with pytest.raises(ValueError, match="px long"):
        table.refine_corners(np.full((120, 160), 90, np.uint8), square / 8, intr)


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


def _rendered_marker(shift, angle_deg, intr, *, side=60.0, size=130, ss=10, seed=0):
    """A DICT_4X4_50 id-0 marker (black border, a 12 px white margin, on gray) of ``side``
    ideal (undistorted) px, centered at the image's middle + shift (2,), rotated by
    angle_deg, seen through intr (9,)'s distortion; each pixel the mean of ss x ss point
    samples (its area), 2 DN noise. Returns (uint8 (size, size), true corners (4, 2) px in
    ArUco order, pixel centers at integers)."""
    cells = cv2.aruco.generateImageMarker(
        cv2.aruco.getPredefinedDictionary(table.ARUCO_DICT), 0, 6) / 255.0  # (6, 6)
    a = np.radians(angle_deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    center = np.full(2, size / 2.0) + shift
    k, dist = (np.asarray(m, np.float64) for m in camera.to_opencv(intr))
    s = (np.arange(size * ss) + 0.5) / ss - 0.5
    uv = np.stack(np.meshgrid(s, s), -1)
    if np.any(dist):  # the ideal pixel each sample sees
        xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), k, dist).reshape(uv.shape)
        uv = xy * intr[:2] + intr[2:4]
    m = (uv - center) @ rot / side + 0.5  # marker coordinates, [0, 1) on the marker
    ij = np.clip((m * 6).astype(int), 0, 5)
    val = np.where(np.all((m >= 0) & (m < 1), -1), cells[ij[..., 1], ij[..., 0]], 1.0)
    val = np.where(np.all(np.abs(m - 0.5) < 0.5 + 12 / side, -1), 0.04 + 0.86 * val, 0.35)
    img = 230 * val.reshape(size, ss, size, ss).mean((1, 3))
    img += 2.0 * np.random.default_rng(seed).standard_normal(img.shape)
    ideal = center + (np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * side / 2) @ rot.T
    xn = np.c_[(ideal - intr[2:4]) / intr[:2], np.ones(4)].reshape(-1, 1, 3)
    true = cv2.projectPoints(xn, np.zeros(3), np.zeros(3), k, dist)[0].reshape(4, 2)
    return np.clip(np.round(img), 0, 255).astype(np.uint8), true


ONE_MARKER = table.FiducialLayout(ids=(0,), centers=np.zeros((1, 2)), size=60.0)


def test_edge_corners_of_rendered_markers_at_fractional_offsets():
    """Corners from the sides' edge lines: within 0.05 px of the truth for area-sampled
    markers at fractional offsets and small rotations (near axis-aligned included, where one
    side's edge stays between the same two pixel rows), under a fifth of cv2's
    CORNER_REFINE_SUBPIX error (0.2 px RMS here)."""
    rng = np.random.default_rng(0)
    intr = np.array([1000.0, 1000.0, 65.0, 65.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    err_cv, err_edges = [], []
    for i, angle in enumerate([0.4, -0.7, 2.5, -4.0, 6.5, -8.0]):
        img, true = _rendered_marker(rng.uniform(-0.5, 0.5, 2), angle, intr, seed=i)
        found = table.detect_fiducials(img, layout=ONE_MARKER)
        err_cv.append(np.linalg.norm(found[0] - true, axis=-1))
        err_edges.append(np.linalg.norm(table.refine_corners(img, found, intr)[0] - true,
                                        axis=-1))
    err_cv, err_edges = np.array(err_cv), np.array(err_edges)
    assert err_edges.max() < 0.05
    assert np.sqrt(np.mean(err_edges**2)) < np.sqrt(np.mean(err_cv**2)) / 5


def test_edge_lines_are_fitted_where_the_sides_are_straight():
    """Under strong barrel distortion (a marker near the principal point at the image's
    corner) the corners are within 0.05 px; lines fitted to the distorted pixels are not
    (the same refinement told there is no distortion: more than 0.3 px)."""
    intr = np.array([300.0, 300.0, 0.0, 0.0, -0.35, 0.12, 0.0, 0.0, 0.0])
    img, true = _rendered_marker(np.array([0.3, -0.2]), 3.0, intr, side=70.0)
    found = table.detect_fiducials(img, layout=ONE_MARKER)
    assert np.linalg.norm(table.refine_corners(img, found, intr)[0] - true, axis=-1).max() < 0.05
    flat = table.refine_corners(img, found, np.r_[intr[:4], np.zeros(5)])
    assert np.linalg.norm(flat[0] - true, axis=-1).max() > 0.3


def test_registration_from_edge_corners_is_closer_to_the_truth(registration, scene,
                                                              registration_pair,
                                                              true_table_left):
    """The simulator's registration pair: points of the working volume (over the arm, up to
    150 mm above the table) land within 0.02 mm of where the true transform puts them (0.011),
    under a third as far as from cv2's corners alone (corner_refinement="subpix": 0.070)."""
    g = np.stack(np.meshgrid([150.0, 250.0, 350.0], [-100.0, -200.0], [0.0, 75.0, 150.0]),
                 -1).reshape(-1, 3)
    x_left = table.apply(np.linalg.inv(true_table_left), g)
    err = np.linalg.norm(table.apply(registration.T_table_left, x_left) - g, axis=-1)
    old = table.register(scene.rig, *registration_pair, layout=scene.layout,
                         corner_refinement="subpix")
    err_old = np.linalg.norm(table.apply(old.T_table_left, x_left) - g, axis=-1)
    assert err.max() < 0.02
    assert err.max() < err_old.max() / 3
    with pytest.raises(ValueError, match="corner_refinement"):
        table.register(scene.rig, *registration_pair, corner_refinement="contour")
