"""Bundle Adjustment in the Large (BAL) problems: the file loader and the BAL camera model.

A BAL file (Agarwal, Snavely, Seitz, Szeliski, ECCV 2010) holds, whitespace separated:

    num_cameras num_points num_observations
    camera_index point_index x y          (num_observations lines)
    9 values per camera, then 3 values per point (any number of values per line)

The BAL camera is ``[r (3, Rodrigues), t (3), f, k1, k2]``. A world point ``X`` projects as
``P = R X + t``, ``p = -P[:2] / P[2]``, ``p' = f (1 + k1 |p|^2 + k2 |p|^4) p`` (pixels, origin at
the image center, y up, as the BAL files use). The loader is I/O at the edge (numpy); the
projection and residuals are pure JAX.
"""
from __future__ import annotations

import bz2
import gzip
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.calibration.rotation import rodrigues_to_matrix

CAMERA_SIZE = 9  # [r (3), t (3), f, k1, k2]
POINT_SIZE = 3


class BALProblem(NamedTuple):
    cameras: np.ndarray  # (C, 9) float64 [rodrigues (3), t (3), f, k1, k2]
    points: np.ndarray  # (P, 3) float64 world points
    cam_idx: np.ndarray  # (M,) int32 camera of each observation
    pt_idx: np.ndarray  # (M,) int32 point of each observation
    obs: np.ndarray  # (M, 2) float64 observed image points, pixels (BAL frame)


class BALFormatError(ValueError):
    """A malformed BAL file; the message names the file and the line."""


def load_bal(path) -> BALProblem:
    """Read a BAL problem file.

    Args:
      path: str or Path of a BAL text file, plain or compressed with bzip2 or gzip (as BAL
        problems are distributed; told by the file's first bytes, not its name).
    Returns:
      BALProblem with float64 cameras (C, 9), points (P, 3), obs (M, 2) and int32 indices (M,).
    Raises:
      FileNotFoundError when the file does not exist; BALFormatError naming the file and line for
      a bad header, a short or unparsable observation line, an index out of range, a non-finite
      value, too few parameter values or trailing data.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"BAL file {path} does not exist")
    numbered = [
        (n, line.split()) for n, line in enumerate(_read_text(path).splitlines(), start=1)
    ]
    numbered = [(n, tokens) for n, tokens in numbered if tokens]

    def fail(line_no, problem):
        where = f"line {line_no}" if line_no is not None else "end of file"
        raise BALFormatError(f"{path}: {where}: {problem}")

    if not numbered:
        fail(None, "empty file, expected a header 'num_cameras num_points num_observations'")
    line_no, header = numbered[0]
    try:
        num_cameras, num_points, num_obs = (int(tok) for tok in header)
    except ValueError:
        fail(line_no, f"header must be three integers "
                      f"'num_cameras num_points num_observations', got {' '.join(header)!r}")
    if num_cameras < 1 or num_points < 1 or num_obs < 1:
        fail(line_no, f"header counts must be positive, got {num_cameras} cameras, "
                      f"{num_points} points, {num_obs} observations")

    obs_lines = numbered[1:1 + num_obs]
    if len(obs_lines) < num_obs:
        fail(None, f"header announces {num_obs} observations, file has {len(obs_lines)} lines")
    cam_idx = np.empty(num_obs, np.int64)
    pt_idx = np.empty(num_obs, np.int64)
    obs = np.empty((num_obs, 2), np.float64)
    for i, (line_no, tokens) in enumerate(obs_lines):
        if len(tokens) != 4:
            fail(line_no, f"observation {i} needs 4 values 'camera point x y', "
                          f"got {len(tokens)}: {' '.join(tokens)!r}")
        try:
            cam_idx[i], pt_idx[i] = int(tokens[0]), int(tokens[1])
            obs[i] = float(tokens[2]), float(tokens[3])
        except ValueError:
            fail(line_no, f"observation {i} is not 'int int float float': {' '.join(tokens)!r}")
        if not 0 <= cam_idx[i] < num_cameras:
            fail(line_no, f"camera index {cam_idx[i]} outside [0, {num_cameras})")
        if not 0 <= pt_idx[i] < num_points:
            fail(line_no, f"point index {pt_idx[i]} outside [0, {num_points})")
        if not np.all(np.isfinite(obs[i])):
            fail(line_no, f"observation {i} has a non-finite coordinate")

    rest = numbered[1 + num_obs:]
    tokens = [tok for _, toks in rest for tok in toks]
    token_lines = np.repeat([n for n, _ in rest], [len(toks) for _, toks in rest])
    expected = CAMERA_SIZE * num_cameras + POINT_SIZE * num_points
    if len(tokens) < expected:
        fail(None, f"expected {expected} camera and point values ({num_cameras} x "
                   f"{CAMERA_SIZE} + {num_points} x {POINT_SIZE}), found {len(tokens)}")
    if len(tokens) > expected:
        fail(int(token_lines[expected]), f"trailing data after the {expected} camera and "
                                         f"point values: {tokens[expected]!r}")
    try:
        values = np.array(tokens, dtype=np.float64)
    except ValueError as error:
        for tok, line_no in zip(tokens, token_lines):
            try:
                float(tok)
            except ValueError:
                fail(int(line_no), f"parameter value {tok!r} is not a number")
        raise BALFormatError(f"{path}: unparsable parameter values") from error
    bad = ~np.isfinite(values)
    if bad.any():
        fail(int(token_lines[np.argmax(bad)]), "non-finite parameter value")
    split = CAMERA_SIZE * num_cameras
    return BALProblem(
        cameras=values[:split].reshape(num_cameras, CAMERA_SIZE),
        points=values[split:].reshape(num_points, POINT_SIZE),
        cam_idx=cam_idx.astype(np.int32),
        pt_idx=pt_idx.astype(np.int32),
        obs=obs,
    )


def _read_text(path: Path) -> str:
    """The text of a BAL file, decompressed when it starts with bzip2's or gzip's magic bytes;
    BALFormatError naming the file when it cannot be decompressed or decoded."""
    with open(path, "rb") as f:
        magic = f.read(3)
    kind, opener = (("bzip2", bz2.open) if magic == b"BZh" else
                    ("gzip", gzip.open) if magic[:2] == b"\x1f\x8b" else ("text", open))
    try:
        with opener(path, "rt", encoding="utf-8") as f:
            return f.read()
    except (OSError, EOFError, UnicodeDecodeError) as err:
        raise BALFormatError(f"{path}: cannot read this {kind} file as BAL text: {err}") from None


class Projection(NamedTuple):
    """The BAL camera model evaluated at matched (camera, point) rows, with its intermediates
    (the closed-form Jacobian of ``bundle`` is built from them). Leading axes (...) as the
    inputs broadcast."""

    rx: jax.Array  # (..., 3) R X, the point rotated into the camera frame
    p_cam: jax.Array  # (..., 3) P = R X + t, camera frame (BAL cameras look along -z)
    p: jax.Array  # (..., 2) -P[:2] / P[2], normalized image point
    r2: jax.Array  # (..., 1) |p|^2
    radial: jax.Array  # (..., 1) 1 + k1 r2 + k2 r2^2
    pixels: jax.Array  # (..., 2) f * radial * p, pixels (origin at the image center, y up)


def projection(rotation, camera, point) -> Projection:
    """The BAL camera model (the module docstring's equations), the one implementation.

    Args:
      rotation: (..., 3, 3) float R of each row's camera (``rodrigues_to_matrix(camera[..., :3])``,
        passed in so that a caller computes it once per camera, not once per observation).
      camera: (..., 9) float [rodrigues (3), t (3), f (px), k1, k2]; point: (..., 3) float world
        points. The leading axes broadcast.
    Returns:
      Projection of (..., ...) arrays. ``R X`` is a multiply and sum, not a batched matrix
      product: XLA:CPU runs a batched 3x3 dot_general several times slower.
    """
    rx = jnp.sum(rotation * point[..., None, :], axis=-1)
    p_cam = rx + camera[..., 3:6]
    p = -p_cam[..., :2] / p_cam[..., 2:3]
    r2 = jnp.sum(p * p, axis=-1, keepdims=True)
    radial = 1.0 + camera[..., 7:8] * r2 + camera[..., 8:9] * r2 * r2
    return Projection(rx, p_cam, p, r2, radial, camera[..., 6:7] * radial * p)


def bal_project(camera, point):
    """Project world points with one BAL camera.

    Args:
      camera: (9,) float [rodrigues (3), t (3), f (px), k1, k2].
      point: (..., 3) float world points.
    Returns:
      (..., 2) image points in pixels (BAL frame: origin at the image center, y up).
    """
    return projection(rodrigues_to_matrix(camera[:3]), camera, point).pixels


def observe(cameras, points, cam_idx, pt_idx) -> Projection:
    """The BAL model at every observation.

    Args:
      cameras: (C, 9) float BAL cameras; points: (P, 3) float world points.
      cam_idx: (M,) int camera of each observation; pt_idx: (M,) int point of each observation.
    Returns:
      Projection of (M, ...) arrays (``.pixels`` (M, 2) the projected observations, pixels).
    """
    rotations = rodrigues_to_matrix(cameras[:, :3])  # (C, 3, 3), once per camera
    return projection(rotations[cam_idx], cameras[cam_idx], points[pt_idx])


def bal_residuals(cameras, points, cam_idx, pt_idx, obs):
    """Reprojection residuals of every observation, projected minus observed.

    Args:
      cameras: (C, 9) float BAL cameras.
      points: (P, 3) float world points.
      cam_idx: (M,) int camera of each observation; pt_idx: (M,) int point of each observation.
      obs: (M, 2) float observed image points, pixels.
    Returns:
      (M, 2) residuals in pixels; the BAL cost is ``0.5 * sum(residuals ** 2)``.
    """
    return observe(cameras, points, cam_idx, pt_idx).pixels - obs
