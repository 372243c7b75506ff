"""Epipolar geometry of a calibrated stereo pair (dissertation 3.4.3) and rectification.

Conventions as ``stereo``: ``R, T`` map left-camera coordinates to right-camera coordinates
(``X_r = R X_l + T``), intrinsics in the ``camera`` layout. Lines are ``(a, b, c)`` with
``a x + b y + c = 0`` in pixels, scaled so ``a^2 + b^2 = 1`` (as cv2.computeCorrespondEpilines).
Epipolar geometry acts on undistorted pixels: undistort observed points first
(``undistorted_pixels``).
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jvtrack.calibration import camera, rotation


def essential(R, T):
    """Essential matrix (3, 3) ``E = [T]_x R``: ``x_r^T E x_l = 0`` for normalized points."""
    return rotation.skew(T) @ R


def fundamental(intrinsics_left, intrinsics_right, R, T):
    """Fundamental matrix (3, 3) ``F = K_r^-T E K_l^-1`` (distortion ignored), scaled to
    ``F[2, 2] = 1`` as cv2.stereoCalibrate reports it: ``u_r^T F u_l = 0`` for undistorted
    pixels (homogeneous)."""
    kl, _ = camera.to_opencv(intrinsics_left)
    kr, _ = camera.to_opencv(intrinsics_right)
    f = camera.invert_camera_matrix(kr).T @ essential(R, T) @ camera.invert_camera_matrix(kl)
    return f / f[2, 2]


def epipolar_lines(points, F):
    """Lines (N, 3) in the second image of points (N, 2) px of the first: ``l = F [p, 1]``,
    normalized to ``a^2 + b^2 = 1``. For lines in the first image of points of the second,
    pass ``F.T``."""
    ph = jnp.concatenate([points, jnp.ones_like(points[:, :1])], axis=-1)
    lines = ph @ F.T
    return lines / jnp.linalg.norm(lines[:, :2], axis=-1, keepdims=True)


def point_line_distance(points, lines):
    """Unsigned distances (N,) px of points (N, 2) to lines (N, 3) (any scale)."""
    num = jnp.abs(jnp.sum(points * lines[:, :2], axis=-1) + lines[:, 2])
    return num / jnp.linalg.norm(lines[:, :2], axis=-1)


def symmetric_epipolar_distance(points_left, points_right, F):
    """Mean of the two point-to-epipolar-line distances (N,) px for matches (N, 2), (N, 2)."""
    d_right = point_line_distance(points_right, epipolar_lines(points_left, F))
    d_left = point_line_distance(points_left, epipolar_lines(points_right, F.T))
    return 0.5 * (d_left + d_right)


def undistorted_pixels(uv, intrinsics):
    """Observed pixels (N, 2) -> undistorted pixels (N, 2) of the same camera (9,)."""
    return camera.normalized_to_pixel(camera.undistort_points(uv, intrinsics), intrinsics)


class Rectification(NamedTuple):
    """Rectifying rotations and projections (layout of cv2.stereoRectify)."""

    R1: jax.Array  # (3, 3) left camera -> rectified left frame
    R2: jax.Array  # (3, 3) right camera -> rectified right frame
    P1: jax.Array  # (3, 4) rectified left projection, px
    P2: jax.Array  # (3, 4) rectified right projection; P2[i, 3] = f * baseline along axis i
    Q: jax.Array  # (4, 4) disparity-to-depth matrix


def rectify(intrinsics_left, intrinsics_right, R, T, image_size):
    """Bouguet's rectification, the rotations of cv2.stereoRectify.

    Each camera turns by half of R (``r_r = rodrigues(-rvec(R) / 2)``), then both by the
    rotation that takes the baseline to the x axis (or y, for a vertical rig):
    ``R1 = W r_r^T``, ``R2 = W r_r``. R1 and R2 equal cv2.stereoRectify's. The new projections
    are this module's choice, not cv2's alpha-dependent one: focal = the smaller of the two
    cameras' focal lengths across the baseline axis (cv2's choice before alpha scaling, without
    its distortion correction), principal point = the image center ((w-1)/2, (h-1)/2) for both
    (zero disparity at infinity). image_size: (2,) [width, height] px.
    """
    half = rotation.rodrigues_to_matrix(-0.5 * rotation.matrix_to_rodrigues(R))
    t = half @ T
    horizontal = jnp.abs(t[0]) > jnp.abs(t[1])
    idx = jnp.where(horizontal, 0, 1)
    c = jnp.where(horizontal, t[0], t[1])
    uu = jnp.where(jnp.arange(3) == idx, jnp.where(c > 0, 1.0, -1.0), 0.0).astype(T.dtype)
    ww = jnp.cross(t, uu)
    nw = jnp.linalg.norm(ww)
    angle = jnp.arccos(jnp.clip(jnp.abs(c) / jnp.linalg.norm(t), -1.0, 1.0))
    ww = ww * jnp.where(nw > 0, angle / jnp.where(nw > 0, nw, 1.0), 0.0)
    w = rotation.rodrigues_to_matrix(ww)
    r1, r2 = w @ half.T, w @ half
    t2 = r2 @ T
    other = 1 - idx  # focal across the baseline (fy for a horizontal rig)
    f = jnp.minimum(intrinsics_left[other], intrinsics_right[other])
    cx, cy = 0.5 * (image_size[0] - 1.0), 0.5 * (image_size[1] - 1.0)
    zero, one = jnp.zeros_like(f), jnp.ones_like(f)
    p1 = jnp.array([[f, zero, cx, zero], [zero, f, cy, zero], [zero, zero, one, zero]])
    p2 = p1.at[idx, 3].set(f * t2[idx])
    q = jnp.array(
        [
            [one, zero, zero, -cx],
            [zero, one, zero, -cy],
            [zero, zero, zero, f],
            [zero, zero, -1.0 / t2[idx], zero],
        ]
    )
    return Rectification(R1=r1, R2=r2, P1=p1, P2=p2, Q=q)


def rectify_points(uv, intrinsics, R_rect, P_rect):
    """Observed pixels (N, 2) -> rectified pixels (N, 2), as cv2.undistortPoints(.., R, P)."""
    xy = camera.undistort_points(uv, intrinsics)
    ray = jnp.concatenate([xy, jnp.ones_like(xy[:, :1])], axis=-1) @ R_rect.T
    p = ray @ P_rect[:, :3].T
    return p[:, :2] / p[:, 2:3]


def rectify_map(intrinsics, R_rect, P_rect, image_size):
    """Rectification look-up maps, as cv2.initUndistortRectifyMap(K, dist, R, P, size, CV_32FC1).

    image_size: static (width, height) ints. Returns (map_x, map_y), each (height, width):
    the source pixel of every rectified pixel (for cv2.remap).
    """
    width, height = image_size
    v, u = jnp.meshgrid(jnp.arange(height), jnp.arange(width), indexing="ij")
    uv = jnp.stack([u, v], axis=-1).reshape(-1, 2).astype(P_rect.dtype)
    kp_inv = camera.invert_camera_matrix(P_rect[:, :3])
    ray = jnp.concatenate([uv, jnp.ones_like(uv[:, :1])], axis=-1) @ (R_rect.T @ kp_inv).T
    src = camera.project_camera_points(ray, intrinsics).reshape(height, width, 2)
    return src[..., 0], src[..., 1]
