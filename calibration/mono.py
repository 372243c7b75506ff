"""Single-camera calibration from planar boards: Zhang's closed form, then joint LM.

Pipeline (all JAX, float64): per-view homographies by normalized DLT; intrinsics from the ``B =
K^-T K^-1`` constraints (Zhang 2000) with zero skew imposed; per-view poses from ``K^-1 H``;
zero initial distortion; then one Levenberg-Marquardt (``least_squares.solve``, jaxopt's, its
Jacobian built from per-view blocks: ``least_squares.view_blocks``) over the
intrinsics ``[fx, fy, cx, cy, k1, k2, p1, p2, k3]`` and every view's ``(rvec, tvec)``,
minimizing pixel reprojection error - the same model and cost as ``cv2.calibrateCamera`` with
flags 0. ``calibrate`` is jitted, vmappable over independent problems of the same shape, and
differentiable (reverse mode) w.r.t. the observed corners (implicit differentiation).

``calibrate`` does not switch on float64: call it under ``jax.enable_x64(True)`` (as
``calibrate_views`` and the CLI do) and pass float64 arrays; in float32 it runs but is not
accurate enough for calibration.

Degenerate views: when all boards are (nearly) parallel Zhang's system loses rank. The board
normals are estimated with a nominal camera (focal = max(width, height), center at the image
center; parallel planes stay parallel under any K) and ``degenerate`` is set when the largest
angle between any two is below ``MIN_BOARD_ANGLE_DEG``. ``calibrate_views`` raises then.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.calibration import camera, compiler_options, least_squares, rotation

MIN_BOARD_ANGLE_DEG = 3.0  # below this largest pairwise angle between board planes: degenerate
MIN_VIEWS = 3


class MonoCalibration(NamedTuple):
    """Result of ``calibrate``. V views, N corners per view."""

    intrinsics: jax.Array  # (9,) [fx, fy, cx, cy, k1, k2, p1, p2, k3], px / unitless
    rvecs: jax.Array  # (V, 3) board -> camera Rodrigues vectors, rad
    tvecs: jax.Array  # (V, 3) board -> camera translations, board units
    rms: jax.Array  # () RMS reprojection error per point, px (as cv2.calibrateCamera)
    per_view_rms: jax.Array  # (V,) RMS per point of each view, px
    covariance: jax.Array  # (9, 9) covariance of the intrinsics, px^2 etc.
    converged: jax.Array  # () bool, LM met its tolerance
    iterations: jax.Array  # () int, LM iterations
    degenerate: jax.Array  # () bool, all boards (nearly) parallel
    max_board_angle: jax.Array  # () largest angle between two board planes, degrees


def _normalizer(points):
    """Hartley normalization of points (N, 2) to zero mean, mean distance sqrt(2): the (3, 3)
    similarity and its inverse (both have the zero-skew camera-matrix form)."""
    mean = jnp.mean(points, axis=0)
    scale = jnp.sqrt(2.0) / jnp.mean(jnp.linalg.norm(points - mean, axis=-1))
    one, zero = jnp.ones_like(scale), jnp.zeros_like(scale)
    t = jnp.array(
        [[scale, zero, -scale * mean[0]], [zero, scale, -scale * mean[1]], [zero, zero, one]]
    )
    return t, camera.invert_camera_matrix(t)


def homography(source, target):
    """Homography H (3, 3) with ``target ~ H @ [source, 1]`` by normalized DLT, H[2, 2] = 1.

    source, target: (N, 2) matching points (N >= 4, not all collinear).
    """
    ts, _ = _normalizer(source)
    tt, tt_inv = _normalizer(target)
    s = source @ ts[:2, :2].T + ts[:2, 2]
    t = target @ tt[:2, :2].T + tt[:2, 2]
    one, zero = jnp.ones_like(s[:, :1]), jnp.zeros_like(s[:, :1])
    sh = jnp.concatenate([s, one], axis=-1)
    rows_u = jnp.concatenate([-sh, zero, zero, zero, t[:, :1] * sh], axis=-1)
    rows_v = jnp.concatenate([zero, zero, zero, -sh, t[:, 1:] * sh], axis=-1)
    a = jnp.concatenate([rows_u, rows_v], axis=0)
    h = tt_inv @ least_squares.null_vector(a).reshape(3, 3) @ ts
    return h / h[2, 2]


def _zhang_row(h, i, j):
    hi, hj = h[:, i], h[:, j]
    return jnp.stack(
        [
            hi[0] * hj[0],
            hi[0] * hj[1] + hi[1] * hj[0],
            hi[1] * hj[1],
            hi[2] * hj[0] + hi[0] * hj[2],
            hi[2] * hj[1] + hi[1] * hj[2],
            hi[2] * hj[2],
        ]
    )


def intrinsics_from_homographies(homographies):
    """Zhang's closed form with zero skew: (V, 3, 3) board->image homographies -> K (3, 3).

    The homographies should be in a normalized pixel frame (O(1) coordinates) for a
    well-conditioned system; ``initial_estimate`` does that. Needs V >= 2 non-parallel boards.
    """
    v12 = jax.vmap(lambda h: _zhang_row(h, 0, 1))(homographies)
    vdiff = jax.vmap(lambda h: _zhang_row(h, 0, 0) - _zhang_row(h, 1, 1))(homographies)
    skew_row = jnp.zeros((1, 6), homographies.dtype).at[0, 1].set(1.0)
    system = jnp.concatenate([v12, vdiff, skew_row * jnp.sqrt(homographies.shape[0])], axis=0)
    b = least_squares.null_vector(system)
    b = b * jnp.sign(b[0])
    b11, b12, b22, b13, b23, b33 = b
    v0 = (b12 * b13 - b11 * b23) / (b11 * b22 - b12**2)
    lam = b33 - (b13**2 + v0 * (b12 * b13 - b11 * b23)) / b11
    alpha = jnp.sqrt(lam / b11)
    beta = jnp.sqrt(lam * b11 / (b11 * b22 - b12**2))
    u0 = -b13 * alpha**2 / lam
    zero, one = jnp.zeros_like(alpha), jnp.ones_like(alpha)
    return jnp.array([[alpha, zero, u0], [zero, beta, v0], [zero, zero, one]])


def pose_from_homography(h, k):
    """Board pose from a board->pixel homography (3, 3) and K (3, 3): (rvec (3,), tvec (3,)).

    The board lies in z = 0 of its frame; the sign is chosen so the board is in front (t_z > 0).
    """
    m = camera.invert_camera_matrix(k) @ h
    lam = 1.0 / jnp.linalg.norm(m[:, 0])
    lam = lam * jnp.sign(m[2, 2])
    r1, r2, t = lam * m[:, 0], lam * m[:, 1], lam * m[:, 2]
    r = rotation.nearest_rotation(jnp.stack([r1, r2, jnp.cross(r1, r2)], axis=-1))
    return rotation.matrix_to_rodrigues(r), t


def _nominal_camera(image_size):
    w, h = image_size[0], image_size[1]
    s = jnp.maximum(w, h)
    zero, one = jnp.zeros_like(s), jnp.ones_like(s)
    return jnp.array([[s, zero, 0.5 * (w - 1)], [zero, s, 0.5 * (h - 1)], [zero, zero, one]])


def max_board_angle(homographies, image_size):
    """Largest angle (degrees) between the planes of any two boards.

    homographies: (V, 3, 3) board -> pixel; image_size: (2,) [width, height] px. Normals come
    from the nominal camera of the module docstring; exact for parallel boards (angle 0).
    """
    kinv = camera.invert_camera_matrix(_nominal_camera(image_size))
    m = kinv @ homographies
    normals = jnp.cross(m[:, :, 0], m[:, :, 1])
    normals = normals / jnp.linalg.norm(normals, axis=-1, keepdims=True)
    cosines = jnp.abs(normals @ normals.T)
    return jnp.degrees(jnp.arccos(jnp.clip(jnp.min(cosines), -1.0, 1.0)))


def initial_estimate(object_points, corners, image_size):
    """Zhang's closed-form estimate.

    object_points: (N, 3) board corners with z = 0; corners: (V, N, 2) observed px;
    image_size: (2,) [width, height] px. Returns (intrinsics (9,) with zero distortion,
    rvecs (V, 3), tvecs (V, 3), homographies (V, 3, 3) board -> px).
    """
    homographies = jax.vmap(homography, in_axes=(None, 0))(object_points[:, :2], corners)
    nominal = _nominal_camera(image_size)  # O(1) coordinates -> px
    norm = camera.invert_camera_matrix(nominal)
    k = nominal @ intrinsics_from_homographies(norm @ homographies)
    rvecs, tvecs = jax.vmap(pose_from_homography, in_axes=(0, None))(homographies, k)
    intrinsics = jnp.concatenate(
        [jnp.stack([k[0, 0], k[1, 1], k[0, 2], k[1, 2]]), jnp.zeros(5, k.dtype)]
    )
    return intrinsics, rvecs, tvecs, homographies


def pack(intrinsics, rvecs, tvecs):
    """Parameter vector (9 + 6V,): intrinsics, then [rvec, tvec] per view."""
    return jnp.concatenate([intrinsics, jnp.concatenate([rvecs, tvecs], axis=-1).ravel()])


def unpack(x):
    """Inverse of ``pack``: (intrinsics (9,), rvecs (V, 3), tvecs (V, 3))."""
    poses = x[camera.INTRINSICS_SIZE :].reshape(-1, camera.POSE_SIZE)
    return x[: camera.INTRINSICS_SIZE], poses[:, :3], poses[:, 3:]


def _view_residuals(intrinsics, pose, object_points, corners):
    """One view's residuals (N * 2,) px: intrinsics (9,), pose (6,) [rvec, tvec]."""
    return (camera.project(object_points, pose[:3], pose[3:], intrinsics) - corners).ravel()


# (V, 2N) residuals of ``pack``-ed x (S = 9 intrinsics, P = 6 per view), block Jacobian, and
# their cost's gradient view by view
_view_blocks = least_squares.view_blocks(_view_residuals, camera.INTRINSICS_SIZE,
                                         camera.POSE_SIZE, data_axes=(None, 0))
_view_gradient = least_squares.view_gradient(_view_residuals, camera.INTRINSICS_SIZE,
                                             camera.POSE_SIZE, data_axes=(None, 0))


def residuals(x, object_points, corners):
    """Reprojection residuals (V * N * 2,) px of ``pack``-ed x; corners (V, N, 2)."""
    return _view_blocks(x, object_points, corners).ravel()


@compiler_options.jit(static_argnames=("maxiter",))
def calibrate(object_points, corners, image_size, *, maxiter=100):
    """Calibrate one camera from V views of a planar board.

    object_points: (N, 3) float64 board corners (z = 0), board units; corners: (V, N, 2)
    float64 observed pixels; image_size: (2,) [width, height] px. Returns MonoCalibration.
    Raises ValueError at trace time for V < 3 or mismatched shapes.
    """
    if corners.ndim != 3 or corners.shape[1:] != (object_points.shape[0], 2):
        raise ValueError(
            f"corners: expected (V, {object_points.shape[0]}, 2), got {corners.shape}"
        )
    if corners.shape[0] < MIN_VIEWS:
        raise ValueError(f"corners: need at least {MIN_VIEWS} views, got {corners.shape[0]}")
    intrinsics0, rvecs0, tvecs0, homographies = initial_estimate(object_points, corners, image_size)
    x0 = pack(intrinsics0, rvecs0, tvecs0)
    result = least_squares.solve(residuals, x0, object_points, corners, maxiter=maxiter,
                                 gradient_fn=_view_gradient)
    intrinsics, rvecs, tvecs = unpack(result.params)
    sq = jnp.sum(result.residual.reshape(corners.shape) ** 2, axis=-1)  # (V, N)
    cov = least_squares.covariance(jax.lax.stop_gradient(result.residual), result.jtj,
                                   camera.INTRINSICS_SIZE, view_size=camera.POSE_SIZE)
    angle = max_board_angle(homographies, image_size)
    return MonoCalibration(
        intrinsics=intrinsics,
        rvecs=rvecs,
        tvecs=tvecs,
        rms=jnp.sqrt(jnp.mean(sq)),
        per_view_rms=jnp.sqrt(jnp.mean(sq, axis=-1)),
        covariance=cov,
        converged=result.converged,
        iterations=result.iterations,
        degenerate=angle < MIN_BOARD_ANGLE_DEG,
        max_board_angle=angle,
    )


def calibrate_views(object_points, corners, image_size, *, names=None, maxiter=100):
    """Host-level entry point: float64 on, input checks, exceptions for bad input.

    object_points: (N, 3); corners: (V, N, 2) px (array-like); image_size: (width, height);
    names: optional V image names used in messages. Returns MonoCalibration with float64
    numpy leaves. Raises ValueError for fewer than 3 views, degenerate (parallel)
    boards, or a solve that did not converge to finite values.
    """
    corners = np.asarray(corners, dtype=np.float64)
    if corners.ndim != 3 or corners.shape[0] < MIN_VIEWS:
        got = corners.shape[0] if corners.ndim == 3 else corners.shape
        raise ValueError(f"calibration needs at least {MIN_VIEWS} views with a board, got {got}")
    with jax.enable_x64(True):
        result = calibrate(
            jnp.asarray(object_points, dtype=jnp.float64),
            jnp.asarray(corners),
            jnp.asarray(image_size, dtype=jnp.float64),
            maxiter=maxiter,
        )
        result = jax.tree_util.tree_map(np.asarray, result)
    which = f" ({', '.join(map(str, names))})" if names is not None else ""
    if bool(result.degenerate):
        raise ValueError(
            f"degenerate views{which}: all boards are nearly parallel (largest angle between "
            f"board planes {float(result.max_board_angle):.2f} deg < {MIN_BOARD_ANGLE_DEG} deg); "
            "tilt the board differently between views"
        )
    if not np.isfinite(result.rms):
        raise ValueError(f"calibration failed{which}: non-finite reprojection error")
    return result
