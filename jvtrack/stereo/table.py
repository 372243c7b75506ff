"""Registration to the operating table (dissertation 7.3.1).

Table frame: origin at the center of the top-left fiducial, X towards the top-right fiducial,
Z up out of the table (towards the cameras), Y = Z x X, so the bottom fiducials have y < 0.
(Figure 7.4's drawing is not in the text; this is the right-handed frame with heights above
the table positive.) The fiducials are four ArUco markers (``cv2.aruco`` DICT_4X4_50, ids
0..3 = top-left, top-right, bottom-right, bottom-left), found automatically where the paper
clicked their centers by hand. Each marker's corners, found by ``cv2.aruco``, are refined as
the intersections of its four sides' edge lines (``refine_corners``: sub-pixel edge samples
across each side, lines fitted in undistorted coordinates, where the sides are straight).
Each camera's pose is the LM solution of the collinearity
equations (``calibration.registration.register_camera``) on the 16 marker corners (4 per
fiducial; their centers are the paper's ground control points); the residuals and the
disagreement between the two poses and the stereo calibration are reported. The transform the
tracker uses is the left pose refined once more by LM on both cameras' corners, the right
camera tied to the left by the stereo calibration.

Also here: the transform of a display's frame (the HoloLens) or of a model (the virtual arm)
to the table from matched 3D points (Umeyama, ``calibration.registration.rigid_transform``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.calibration import camera, lm, registration, rotation
from jvtrack.stereo import rig

ARUCO_DICT = cv2.aruco.DICT_4X4_50
UP = (0.0, 0.0, 1.0)  # the table's normal towards the cameras, in the table frame (+Z)


class FiducialLayout(NamedTuple):
    """Where the four fiducials sit on the table (mm, table frame)."""

    ids: tuple  # (4,) ArUco ids: top-left, top-right, bottom-right, bottom-left
    centers: np.ndarray  # (4, 2) marker centers (x, y), mm; centers[0] = (0, 0)
    size: float  # marker side (black square), mm

    def corners(self) -> np.ndarray:
        """(4, 4, 3) table coordinates of each marker's corners in ArUco order (the marker
        image's top-left, top-right, bottom-right, bottom-left; image top towards +Y)."""
        h = self.size / 2.0
        offsets = np.array([[-h, h], [h, h], [h, -h], [-h, -h]])
        xy = self.centers[:, None, :] + offsets[None]
        return np.concatenate([xy, np.zeros(xy.shape[:2] + (1,))], axis=-1)


DEFAULT_LAYOUT = FiducialLayout(
    ids=(0, 1, 2, 3),
    centers=np.array([[0.0, 0.0], [500.0, 0.0], [500.0, -300.0], [0.0, -300.0]]),
    size=60.0,
)


def detect_fiducials(image_rgb, *, layout: FiducialLayout = DEFAULT_LAYOUT) -> np.ndarray:
    """The four fiducials' corners in an image.

    image_rgb: (H, W, 3) uint8 RGB (or (H, W) gray). Returns (4, 4, 2) float64 pixels, the
    corners of the markers in layout order (ids), each in ArUco corner order, refined to
    sub-pixel accuracy. Raises ValueError naming the missing ids.
    """
    img = np.asarray(image_rgb)
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(ARUCO_DICT), params)
    corners, ids, _ = detector.detectMarkers(gray)
    found = {} if ids is None else {int(i): c.reshape(4, 2) for i, c in zip(ids.ravel(), corners)}
    missing = [i for i in layout.ids if i not in found]
    if missing:
        raise ValueError(f"fiducial markers not found: ids {missing} (found {sorted(found)})")
    return np.stack([found[i] for i in layout.ids]).astype(np.float64)


EDGE_HALF_WIDTH = 3.0  # px sampled either side of a marker side, across it
EDGE_STEP = 0.25  # px between samples across a side
EDGE_SPACING = 0.5  # px between the profiles along a side
EDGE_TRIM = 0.15  # fraction of a side left out at each end (the other sides' edges)
CORNER_REFINEMENTS = ("edges", "subpix")


def refine_corners(image_rgb, corners, intrinsics, *, iterations=2) -> np.ndarray:
    """Marker corners refined as the intersections of their sides' edge lines.

    image_rgb: (H, W, 3) uint8 RGB (or (H, W) gray); corners: (M, 4, 2) px, each marker's
    corners in order around it (``detect_fiducials``); intrinsics: (9,) the camera's. Each side
    is sampled by profiles across it (every EDGE_SPACING px, its ends trimmed by EDGE_TRIM,
    bilinear, EDGE_STEP apart over +-EDGE_HALF_WIDTH px); a profile's edge is the centroid of
    its derivative, signed so that the side's dark-to-bright step is positive (the noise of
    the flat parts then averages out instead of pulling the centroid to the profile's middle,
    and a partly covered pixel moves it continuously; profiles with less than half the side's
    median contrast, crossed by something else, are left out). The edge points are
    undistorted, where a marker's straight sides stay straight, a total-least-squares line is
    fitted per side, and adjacent lines are intersected and distorted back; ``iterations``
    times, each around the previous corners. (cv2's CORNER_REFINE_SUBPIX refines each corner
    within one small window; the lines use the whole length of each side.) Returns
    (M, 4, 2) float64 px. Raises ValueError for a side shorter than 8 px or without an edge.
    """
    img = np.asarray(image_rgb)
    gray = (cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img).astype(np.float32)
    k, dist = (np.asarray(a, np.float64) for a in camera.to_opencv(np.asarray(intrinsics)))
    offsets = np.arange(-EDGE_HALF_WIDTH, EDGE_HALF_WIDTH + 1e-9, EDGE_STEP)
    mids = (offsets[:-1] + offsets[1:]) / 2.0
    out = np.array(corners, np.float64)
    for m in range(out.shape[0]):
        for _ in range(iterations):
            lines = [_side_line(gray, out[m, s], out[m, (s + 1) % 4], offsets, mids, k, dist)
                     for s in range(4)]
            xy = np.array([_intersect(lines[s - 1], lines[s]) for s in range(4)])
            pts = np.concatenate([xy, np.ones((4, 1))], -1).reshape(-1, 1, 3)
            out[m] = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k, dist)[0].reshape(4, 2)
    return out


def _side_line(gray, a, b, offsets, mids, k, dist):
    """Line (3,) (n . x + c = 0, |n| = 1) in undistorted normalized coordinates through the
    edge points of the side from pixel a (2,) to b (2,)."""
    length = float(np.linalg.norm(b - a))
    if length < 8.0:
        raise ValueError(f"refine_corners: a marker side is {length:.1f} px long (at least 8)")
    d = (b - a) / length
    n = np.array([-d[1], d[0]])
    ts = np.arange(EDGE_TRIM * length, (1.0 - EDGE_TRIM) * length, EDGE_SPACING)
    grid = (a + ts[:, None, None] * d + offsets[None, :, None] * n).astype(np.float32)
    prof = cv2.remap(gray, grid[..., 0], grid[..., 1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)  # (S, O)
    g = np.diff(prof, axis=1)
    g = g * np.sign(np.sum(g))  # dark to bright positive, for the side as a whole
    w = g.sum(axis=1)
    keep = (w > 0) & (w > 0.5 * np.median(w))
    if keep.sum() < 2:
        raise ValueError("refine_corners: no edge across a marker side")
    off = (g[keep] @ mids) / w[keep]
    pts = a + ts[keep, None] * d + off[:, None] * n
    q = cv2.undistortPoints(pts.reshape(-1, 1, 2), k, dist).reshape(-1, 2)
    center = q.mean(axis=0)
    normal = np.linalg.svd(q - center)[2][1]
    return np.array([normal[0], normal[1], -normal @ center])


def _intersect(l1, l2):
    p = np.cross(l1, l2)
    return p[:2] / p[2]


class CameraRegistration(NamedTuple):
    """One camera's pose in the table frame (numpy float64)."""

    rvec: np.ndarray  # (3,) OpenCV table -> camera Rodrigues vector
    tvec: np.ndarray  # (3,) table -> camera translation, mm
    rms: float  # RMS reprojection error of the 16 corners, px
    residuals: np.ndarray  # (16, 2) reprojection residuals, px


class TableRegistration(NamedTuple):
    """Both cameras registered to the table, and the transform the tracker uses."""

    left: CameraRegistration
    right: CameraRegistration
    T_table_left: np.ndarray  # (4, 4) left-camera coordinates -> table coordinates
    stereo_rotation_deg: float  # angle between the registered and calibrated R, degrees
    stereo_translation: float  # |registered T - calibrated T|, mm
    calibration: str  # rig.fingerprint of the calibration used


def register_camera(corners_px, intrinsics, *, layout=DEFAULT_LAYOUT) -> CameraRegistration:
    """LM registration of one camera from its detected fiducial corners (4, 4, 2) px."""
    world = layout.corners().reshape(-1, 3)
    image = np.asarray(corners_px, np.float64).reshape(-1, 2)
    with jax.enable_x64(True):
        pose = registration.register_camera(world, image, np.asarray(intrinsics, np.float64))
        res = registration.collinearity_residuals(
            np.concatenate([pose.opk, pose.center]), world, image, intrinsics
        )
        rvec, tvec = np.asarray(pose.rvec), np.asarray(pose.tvec)
        res = np.asarray(res).reshape(-1, 2)
    return CameraRegistration(rvec, tvec, float(np.sqrt(np.mean(np.sum(res**2, -1)))), res)


def _stereo_residuals(x, world, obs_l, obs_r, intr_l, intr_r, r_lr, t_lr):
    """Pixel residuals (4N,) of the left pose x = [rvec, tvec] in both cameras, the right
    camera placed by the stereo calibration (X_r = R X_l + T)."""
    r_l = rotation.rodrigues_to_matrix(x[:3])
    res_l = camera.project(world, x[:3], x[3:], intr_l) - obs_l
    rvec_r = rotation.matrix_to_rodrigues(r_lr @ r_l)
    res_r = camera.project(world, rvec_r, r_lr @ x[3:] + t_lr, intr_r) - obs_r
    return jnp.concatenate([res_l.ravel(), res_r.ravel()])


@jax.jit
def _refine_stereo(x0, world, obs_l, obs_r, intr_l, intr_r, r_lr, t_lr):
    return lm.solve(_stereo_residuals, x0, world, obs_l, obs_r, intr_l, intr_r, r_lr, t_lr,
                    maxiter=50).params


def rotation_angle_deg(r_a, r_b) -> float:
    """The angle (degrees) of the rotation between two (3, 3) rotation matrices (float64
    numpy): ``arccos((trace(r_a r_b^T) - 1) / 2)``."""
    cos = (np.trace(np.asarray(r_a) @ np.asarray(r_b).T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def _matrix(rvec, tvec):
    with jax.enable_x64(True):
        r = np.asarray(rotation.rodrigues_to_matrix(np.asarray(rvec, np.float64)))
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r, tvec
    return m


def register(stereo_rig, left_rgb, right_rgb, *, layout=DEFAULT_LAYOUT,
             corner_refinement="edges") -> TableRegistration:
    """Register a calibrated rig to the table from one image per camera (fiducials visible).

    The tracker's transform comes from the left camera (triangulated points are in its frame);
    the right camera's registration checks it against the stereo calibration.
    corner_refinement: "edges" (``refine_corners``) or "subpix" (cv2's corners as found, the
    registration before record 50, for comparison).
    """
    if corner_refinement not in CORNER_REFINEMENTS:
        raise ValueError(f"corner_refinement must be one of {CORNER_REFINEMENTS}, got "
                         f"{corner_refinement!r}")
    regs, corners = [], []
    for side, img, intr in zip(("left", "right"), (left_rgb, right_rgb), stereo_rig.intrinsics):
        try:
            found = detect_fiducials(img, layout=layout)
            if corner_refinement == "edges":
                found = refine_corners(img, found, intr)
        except ValueError as e:
            raise ValueError(f"{side} image: {e}") from None
        corners.append(found)
        regs.append(register_camera(corners[-1], intr, layout=layout))
    m_l, m_r = _matrix(regs[0].rvec, regs[0].tvec), _matrix(regs[1].rvec, regs[1].tvec)
    rel = m_r @ np.linalg.inv(m_l)  # left camera -> right camera, from the registration
    # the tracker's pose: the left camera's, refined by LM on both cameras' corners with the
    # right camera tied to it by the calibration (the baseline fixes the depth that one
    # camera's 16 corners leave uncertain)
    with jax.enable_x64(True):
        x = _refine_stereo(
            np.concatenate([regs[0].rvec, regs[0].tvec]), layout.corners().reshape(-1, 3),
            corners[0].reshape(-1, 2), corners[1].reshape(-1, 2), stereo_rig.intrinsics[0],
            stereo_rig.intrinsics[1], stereo_rig.R, stereo_rig.T,
        )
        x = np.asarray(x)
    return TableRegistration(
        left=regs[0],
        right=regs[1],
        T_table_left=np.linalg.inv(_matrix(x[:3], x[3:])),
        stereo_rotation_deg=rotation_angle_deg(rel[:3, :3], stereo_rig.R),
        stereo_translation=float(np.linalg.norm(rel[:3, 3] - stereo_rig.T)),
        calibration=rig.fingerprint(stereo_rig),
    )


def save(path, reg: TableRegistration, *, layout=DEFAULT_LAYOUT) -> None:
    """Write table.json: the transform, both poses with their residuals, the calibration's
    fingerprint and the fiducial layout."""
    cams = {
        side: {"rvec": c.rvec.tolist(), "tvec": c.tvec.tolist(), "rms_px": c.rms,
               "residuals_px": c.residuals.tolist()}
        for side, c in (("left", reg.left), ("right", reg.right))
    }
    out = {
        "T_table_left": reg.T_table_left.tolist(),
        **cams,
        "stereo_check": {"rotation_deg": reg.stereo_rotation_deg,
                         "translation": reg.stereo_translation},
        "calibration": reg.calibration,
        "layout": {"ids": list(layout.ids), "centers": layout.centers.tolist(),
                   "size": layout.size},
    }
    Path(path).write_text(json.dumps(out, indent=2) + "\n")


def load_transform(path, stereo_rig) -> np.ndarray:
    """T_table_left (4, 4) from a table.json, checked against the calibration in use.

    Raises FileNotFoundError, or ValueError when the file is not a registration or was made
    with another calibration.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"table registration not found: {path}")
    try:
        d = json.loads(path.read_text())
        m = np.asarray(d["T_table_left"], np.float64)
        fp = d["calibration"]
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError):
        raise ValueError(
            f"{path}: not a table registration (written by 'jvtrack stereo register')"
        ) from None
    if m.shape != (4, 4):
        raise ValueError(f"{path}: T_table_left must be 4x4, got {m.shape}")
    if fp != rig.fingerprint(stereo_rig):
        raise ValueError(
            f"{path}: registered with another calibration (fingerprint {fp}, this calibration "
            f"{rig.fingerprint(stereo_rig)}); run 'jvtrack stereo register' again"
        )
    return m


class FrameTransform(NamedTuple):
    """``target = scale * R @ source + t`` between two frames, with its fit residuals."""

    matrix: np.ndarray  # (4, 4) homogeneous source -> target (scale folded into the 3x3)
    scale: float
    rms: float  # RMS residual distance, target units
    residuals: np.ndarray  # (N,) residual distance per point


def fit_transform(source, target, *, with_scale=False) -> FrameTransform:
    """Transform between frames from matched points (N >= 3, not collinear): for a display
    (the HoloLens: fiducials located in its frame -> their table coordinates) or for a model
    (the virtual arm's landmarks -> where they lie on the table). source, target: (N, 3)."""
    source, target = np.asarray(source, np.float64), np.asarray(target, np.float64)
    if source.shape != target.shape or source.ndim != 2 or source.shape[1] != 3:
        raise ValueError(f"fit_transform: expected two (N, 3) arrays, got {source.shape}, "
                         f"{target.shape}")
    if source.shape[0] < 3:
        raise ValueError(f"fit_transform: need at least 3 matched points, got {source.shape[0]}")
    with jax.enable_x64(True):
        fit = registration.rigid_transform(source, target, with_scale=with_scale)
        r, t, s = np.asarray(fit.R), np.asarray(fit.t), float(fit.scale)
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = s * r, t
    resid = np.linalg.norm(target - (source @ m[:3, :3].T + t), axis=-1)
    return FrameTransform(m, s, float(np.sqrt(np.mean(resid**2))), resid)


def apply(matrix, points):
    """Points (..., 3) through a (4, 4) transform."""
    p = np.asarray(points, np.float64)
    return p @ matrix[:3, :3].T + matrix[:3, 3]
