"""Pinhole camera with radial and tangential distortion (dissertation 3.16-3.22), OpenCV layout.

Intrinsics are one flat vector, so that solvers can stack them with poses::

    intrinsics: (..., 9) [fx, fy, cx, cy, k1, k2, p1, p2, k3]
                 focal lengths and principal point in pixels; intrinsics[..., 4:] is OpenCV's
                 ``dist`` (k1, k2, p1, p2, k3) unchanged.

A pose is OpenCV's ``(rvec, tvec)``: ``X_cam = R(rvec) @ X_world + tvec`` with the camera
looking down +z, x right, y down. Pixel centers are at integer coordinates (as OpenCV).

Distortion (3.21, 3.22; identical to OpenCV's 5-coefficient model), on normalized coordinates
``(x, y) = (X/Z, Y/Z)`` with ``r^2 = x^2 + y^2``::

    x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
    u = fx x_d + cx,  v = fy y_d + cy

(The dissertation writes 3.21 and 3.22 as two separate corrections; applied together they are
this model.) All functions work in the input dtype and broadcast over leading axes as stated.
"""

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.calibration import rotation

INTRINSICS_SIZE = 9
POSE_SIZE = 6  # [rvec (3), tvec (3)]


def from_opencv(camera_matrix, dist):
    """OpenCV ``K`` (3, 3) and ``dist`` -> intrinsics (9,) float64 (numpy, at the I/O edge).

    dist: 4 or 5 coefficients (k1, k2, p1, p2[, k3]); a missing k3 is 0. ``K`` must have zero
    skew and K[2] = [0, 0, 1]. Raises ValueError otherwise.
    """
    k = np.asarray(camera_matrix, dtype=np.float64)
    d = np.asarray(dist, dtype=np.float64).ravel()
    if k.shape != (3, 3):
        raise ValueError(f"camera_matrix: expected shape (3, 3), got {k.shape}")
    if abs(k[0, 1]) > 1e-12 or not np.allclose(k[2], [0.0, 0.0, 1.0]):
        raise ValueError(f"camera_matrix: expected zero skew and last row [0, 0, 1], got {k}")
    if d.size not in (4, 5):
        raise ValueError(
            f"dist: expected 4 or 5 coefficients (k1, k2, p1, p2[, k3]), got {d.size}"
        )
    d = np.concatenate([d, np.zeros(5 - d.size)])
    return np.concatenate([[k[0, 0], k[1, 1], k[0, 2], k[1, 2]], d])


def to_opencv(intrinsics):
    """Intrinsics (..., 9) -> (``K`` (..., 3, 3), ``dist`` (..., 5)) in OpenCV's layout."""
    fx, fy, cx, cy = (intrinsics[..., i] for i in range(4))
    zero, one = jnp.zeros_like(fx), jnp.ones_like(fx)
    k = jnp.stack(
        [
            jnp.stack([fx, zero, cx], axis=-1),
            jnp.stack([zero, fy, cy], axis=-1),
            jnp.stack([zero, zero, one], axis=-1),
        ],
        axis=-2,
    )
    return k, intrinsics[..., 4:]


def invert_camera_matrix(k):
    """Inverse (..., 3, 3) of zero-skew camera matrices (..., 3, 3) ``[[fx, 0, cx], [0, fy, cy],
    [0, 0, 1]]``, in closed form (no LU: cheaper to compile and exact)."""
    fx, fy, cx, cy = k[..., 0, 0], k[..., 1, 1], k[..., 0, 2], k[..., 1, 2]
    zero, one = jnp.zeros_like(fx), jnp.ones_like(fx)
    return jnp.stack(
        [
            jnp.stack([1.0 / fx, zero, -cx / fx], axis=-1),
            jnp.stack([zero, 1.0 / fy, -cy / fy], axis=-1),
            jnp.stack([zero, zero, one], axis=-1),
        ],
        axis=-2,
    )


def distort(xy, dist):
    """Apply lens distortion to normalized image coordinates.

    xy: (..., 2) undistorted normalized coordinates (X/Z, Y/Z); dist: (5,) [k1, k2, p1, p2,
    k3] of one camera (vmap for several). Returns (..., 2) distorted normalized coordinates.
    """
    x, y = xy[..., 0], xy[..., 1]
    k1, k2, p1, p2, k3 = dist[0], dist[1], dist[2], dist[3], dist[4]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return jnp.stack([xd, yd], axis=-1)


def undistort(xy_distorted, dist, *, iterations=20):
    """Invert ``distort`` by Newton's method (fixed iteration count, differentiable).

    xy_distorted: (..., 2) distorted normalized coordinates; dist as in ``distort``.
    Returns (..., 2) undistorted normalized coordinates. Converges to machine precision in a
    few iterations inside the region where the distortion is invertible (cv2.undistortPoints
    uses 5 fixed-point iterations and is less exact far from the center).
    """

    def newton(_, xy):
        value = distort(xy, dist)
        flat = xy.reshape(-1, 2)
        jac = jax.vmap(jax.jacfwd(lambda p: distort(p, dist)))(flat).reshape(xy.shape + (2,))
        det = jac[..., 0, 0] * jac[..., 1, 1] - jac[..., 0, 1] * jac[..., 1, 0]
        err = value - xy_distorted
        dx = (jac[..., 1, 1] * err[..., 0] - jac[..., 0, 1] * err[..., 1]) / det
        dy = (-jac[..., 1, 0] * err[..., 0] + jac[..., 0, 0] * err[..., 1]) / det
        return xy - jnp.stack([dx, dy], axis=-1)

    return jax.lax.fori_loop(0, iterations, newton, xy_distorted)


def normalized_to_pixel(xy, intrinsics):
    """Distorted normalized coordinates (..., 2) -> pixels (..., 2); intrinsics (9,)."""
    return xy * intrinsics[0:2] + intrinsics[2:4]


def pixel_to_normalized(uv, intrinsics):
    """Pixels (..., 2) -> distorted normalized coordinates (..., 2); intrinsics (9,)."""
    return (uv - intrinsics[2:4]) / intrinsics[0:2]


def project_camera_points(points_cam, intrinsics):
    """Camera-frame points (..., 3) -> pixels (..., 2) through distortion; intrinsics (9,).

    Points must be in front of the camera (Z > 0); Z <= 0 gives meaningless values.
    """
    xy = points_cam[..., :2] / points_cam[..., 2:3]
    return normalized_to_pixel(distort(xy, intrinsics[4:]), intrinsics)


def transform(points, rvec, tvec):
    """World points (N, 3) -> camera frame (N, 3): ``R(rvec) @ X + tvec``; rvec, tvec (3,)."""
    return points @ rotation.rodrigues_to_matrix(rvec).T + tvec


def project(points, rvec, tvec, intrinsics):
    """Project world points into one camera, as ``cv2.projectPoints``.

    points: (N, 3) world coordinates; rvec, tvec: (3,) OpenCV pose (world -> camera);
    intrinsics: (9,). Returns (N, 2) pixels. For several cameras, ``jax.vmap`` over
    (rvec, tvec, intrinsics) (see ``project_cameras``).
    """
    return project_camera_points(transform(points, rvec, tvec), intrinsics)


project_cameras = jax.vmap(project, in_axes=(None, 0, 0, 0))
"""points (N, 3), rvecs (C, 3), tvecs (C, 3), intrinsics (C, 9) -> (C, N, 2) pixels."""


def undistort_points(uv, intrinsics, *, iterations=20):
    """Pixels (N, 2) -> undistorted normalized coordinates (N, 2), as ``cv2.undistortPoints``
    (without R and P). intrinsics: (9,).
    """
    return undistort(pixel_to_normalized(uv, intrinsics), intrinsics[4:], iterations=iterations)


def collinearity(points, opk, center, *, focal, principal):
    """Collinearity equations (3.20) in the dissertation's photo coordinates, no distortion.

    points: (N, 3) object-space coordinates (X_A, Y_A, Z_A); opk: (3,) omega, phi, kappa
    (radians) of M (3.19); center: (3,) projection center (X_L, Y_L, Z_L); focal: f (scalar)
    or (2,) [f_x, f_y]; principal: (2,) [x_o, y_o]. All lengths in image units (pixels).
    Returns (N, 2) photo coordinates ``x_a = x_o - f r / q``, ``y_a = y_o - f s / q`` with
    ``[r, s, q] = M (X_A - X_L)``. The photo frame has y up and the camera looking down -z;
    pixel coordinates of the same point are ``u = x_a``, ``v = 2 y_o - y_a``, which equals
    ``project`` with ``rotation.opk_to_opencv(opk, center)`` and ``K = [[f_x, 0, x_o],
    [0, f_y, y_o], [0, 0, 1]]``.
    """
    rsq = (points - center) @ rotation.opk_to_matrix(opk).T
    f = jnp.broadcast_to(jnp.asarray(focal, dtype=rsq.dtype), (2,))
    return principal - f * rsq[:, :2] / rsq[:, 2:3]


def photo_to_pixel(xy_photo, principal):
    """Photo coordinates (..., 2) (y up, 3.20) -> pixel coordinates (..., 2) (y down)."""
    return jnp.stack([xy_photo[..., 0], 2.0 * principal[1] - xy_photo[..., 1]], axis=-1)
