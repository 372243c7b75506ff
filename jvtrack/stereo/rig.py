"""A calibrated stereo rig: the JSON that ``jvtrack calibrate stereo`` writes, and the default.

File format (``calibrate stereo``): ``{"rms", "left": {"K", "dist", "rms"}, "right": {...},
"R", "T"}`` (optionally ``"image_size": [width, height]``), K 3x3, dist [k1, k2, p1, p2, k3],
``R, T`` mapping left-camera to right-camera coordinates (``X_r = R X_l + T``, as
cv2.stereoCalibrate), T in the calibration's length unit.

The shipped default (``data/default_rig.json``, built by ``default_rig_geometry``) is the
simulator's rig, in mm: two 1280x720 cameras (fx about 1100 px, a 60 degree horizontal field
of view, mild barrel distortion, cx != cy) 300 mm apart, 850 mm above the table and 250 mm in
front of its center, both aimed at a point 60 mm above the table's center (20 degrees from vertical,
converging by 20.5 degrees). Its rms values are 0: the rig is synthetic and its calibration exact.
"""

from __future__ import annotations

import hashlib
import json
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import jax
import numpy as np

from jvtrack.calibration import camera


class StereoRig(NamedTuple):
    """Both cameras' intrinsics and the left -> right pose (numpy float64)."""

    intrinsics: np.ndarray  # (2, 9) [left, right] camera layout [fx, fy, cx, cy, k1..k3]
    R: np.ndarray  # (3, 3) left-camera -> right-camera rotation
    T: np.ndarray  # (3,) left-camera -> right-camera translation, length unit (mm)
    image_size: tuple | None  # (width, height) px, or None when the file has none


def _camera(d, side, source):
    if not isinstance(d.get(side), dict) or "K" not in d[side] or "dist" not in d[side]:
        raise ValueError(f"{source}: not a stereo calibration: no '{side}' camera with K and dist")
    try:
        return camera.from_opencv(d[side]["K"], d[side]["dist"])
    except (ValueError, TypeError) as e:
        raise ValueError(f"{source}: {side} camera: {e}") from None


def rig_from_dict(d: dict, *, source="calibration") -> StereoRig:
    """A StereoRig from a parsed calibration JSON; ValueError naming the problem otherwise."""
    if not isinstance(d, dict) or "R" not in d or "T" not in d:
        raise ValueError(
            f"{source}: not a stereo calibration (expected keys left, right, R, T as written by "
            "'jvtrack calibrate stereo')"
        )
    intr = np.stack([_camera(d, "left", source), _camera(d, "right", source)])
    r = np.asarray(d["R"], np.float64)
    t = np.asarray(d["T"], np.float64).ravel()
    if r.shape != (3, 3) or t.shape != (3,):
        raise ValueError(f"{source}: R must be 3x3 and T 3 values, got {r.shape} and {t.shape}")
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) <= 0:
        raise ValueError(f"{source}: R is not a rotation matrix")
    if np.linalg.norm(t) == 0:
        raise ValueError(f"{source}: T is zero: the two cameras coincide")
    size = d.get("image_size")
    size = None if size is None else (int(size[0]), int(size[1]))
    return StereoRig(intrinsics=intr, R=r, T=t, image_size=size)


def load_rig(path) -> StereoRig:
    """Read a stereo calibration JSON (FileNotFoundError / ValueError naming the file)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"calibration file not found: {path}")
    try:
        d = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: not a JSON file ({e})") from None
    return rig_from_dict(d, source=str(path))


def rig_to_dict(rig: StereoRig, *, rms=(0.0, 0.0, 0.0)) -> dict:
    """The calibrate-stereo JSON layout of a rig; rms = (stereo, left, right) px."""
    cams = {}
    for side, intr, r in zip(("left", "right"), rig.intrinsics, rms[1:]):
        with jax.enable_x64(True):  # K as given (jax rounds to float32 without x64)
            k, dist = camera.to_opencv(np.asarray(intr, np.float64))
        cams[side] = {"K": np.asarray(k).tolist(), "dist": np.asarray(dist).tolist(), "rms": r}
    out = {"rms": rms[0], **cams, "R": rig.R.tolist(), "T": rig.T.tolist()}
    if rig.image_size is not None:
        out["image_size"] = list(rig.image_size)
    return out


def default_rig() -> StereoRig:
    """The shipped simulator rig (mm), read from ``jvtrack/stereo/data/default_rig.json``."""
    text = resources.files("jvtrack.stereo").joinpath("data/default_rig.json").read_text()
    return rig_from_dict(json.loads(text), source="default_rig.json")


def fingerprint(rig: StereoRig) -> str:
    """A short hash of the rig's numbers (rounded to 1e-6), to tie a table registration to the
    calibration it was made with."""
    values = np.concatenate([rig.intrinsics.ravel(), rig.R.ravel(), rig.T.ravel()])
    return hashlib.sha256(np.round(values, 6).astype(np.float64).tobytes()).hexdigest()[:16]


def look_at(position, target, *, right=(1.0, 0.0, 0.0)):
    """World -> camera rotation (3, 3) of a camera at ``position`` (3,) looking at ``target``
    (3,), image x as close to the world direction ``right`` as possible (y down, z forward)."""
    z = np.asarray(target, float) - np.asarray(position, float)
    z /= np.linalg.norm(z)
    x = np.asarray(right, float) - np.dot(right, z) * z
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def default_rig_geometry():
    """The default rig's camera poses in the table frame (mm, table z up, see simulate).

    Returns ((R_left, t_left), (R_right, t_right), intrinsics (2, 9)): OpenCV table -> camera
    poses and both cameras' intrinsics. ``data/default_rig.json`` is ``rig_to_dict`` of these.
    """
    target = np.array([250.0, -150.0, 60.0])
    poses = []
    for x in (100.0, 400.0):
        c = np.array([x, -400.0, 850.0])
        r = look_at(c, target)
        poses.append((r, -r @ c))
    intr = np.array(
        [
            [1105.3, 1104.1, 646.2, 357.4, -0.062, 0.081, 0.0006, -0.0004, -0.021],
            [1098.7, 1099.5, 633.8, 364.9, -0.058, 0.074, -0.0003, 0.0005, -0.018],
        ]
    )
    return poses[0], poses[1], intr


def rig_from_poses(left, right, intrinsics, *, image_size=(1280, 720)) -> StereoRig:
    """The stereo calibration of two table -> camera poses ``(R, t)``: R = R_r R_l^T,
    T = t_r - R t_l."""
    (rl, tl), (rr, tr) = left, right
    r = rr @ rl.T
    return StereoRig(np.asarray(intrinsics, float), r, tr - r @ tl, tuple(image_size))
