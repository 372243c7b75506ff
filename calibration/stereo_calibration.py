"""Stereo calibration: joint LM over both cameras' intrinsics, the relative pose and the boards.

Unknowns (one ``least_squares.solve``, jaxopt's Levenberg-Marquardt): left and right intrinsics
(9 + 9, ``camera`` layout), the relative pose ``(rvec, tvec)`` (a Rodrigues vector: minimal, 3
parameters) and each view's board pose in the left camera. The right camera sees view i at ``R @
(R_i X + t_i) + T``: ``R, T`` map left-camera coordinates to right-camera coordinates, as
``cv2.stereoCalibrate`` returns them. The cost is the pixel reprojection error in both images,
the same as cv2.stereoCalibrate with ``CALIB_USE_INTRINSIC_GUESS`` (all five distortion
coefficients free).

Initial values: Zhang's closed form for each camera (``mono.initial_estimate``, zero
distortion; as ``cv2.stereoCalibrate`` initializes the intrinsics itself), the relative pose
from the per-view poses (rotation: the SO(3) projection of the mean of ``R_r,i R_l,i^T``;
translation: the per-axis median of ``t_r,i - R t_l,i``). No mono LM of each camera comes first:
the joint LM from the closed form reaches the same optimum, and the one jitted function holds
one LM instead of three (decision record: "Calibration: Ceres' trust-region LM instead of
jaxopt's, blocks per view, legacy XLA emitters"). The LM's Jacobian is built from per-view blocks
(``least_squares.view_blocks``: 24 shared parameters, 6 per view); the covariance of the
24 camera parameters is the Schur complement of the view poses in ``J^T J`` at the optimum
(``least_squares.covariance``).

Like ``mono.calibrate``, ``calibrate`` is jitted, expects float64 inputs under
``jax.enable_x64(True)`` (``calibrate_views`` sets it), works under vmap and is differentiable
w.r.t. the corners (reverse mode).
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.calibration import camera, compiler_options, least_squares, mono, rotation

_N_CAMERA = 2 * camera.INTRINSICS_SIZE + camera.POSE_SIZE  # 24 parameters before the views


class StereoCalibration(NamedTuple):
    """Result of ``calibrate``. V views, N corners per view."""

    intrinsics_left: jax.Array  # (9,) left camera [fx, fy, cx, cy, k1, k2, p1, p2, k3]
    intrinsics_right: jax.Array  # (9,) right camera
    rvec: jax.Array  # (3,) Rodrigues vector of R, rad
    R: jax.Array  # (3, 3) left-camera -> right-camera rotation
    T: jax.Array  # (3,) left-camera -> right-camera translation, board units
    rvecs: jax.Array  # (V, 3) board -> left camera rotations
    tvecs: jax.Array  # (V, 3) board -> left camera translations
    rms: jax.Array  # () RMS per point over both cameras, px (as cv2.stereoCalibrate)
    rms_left: jax.Array  # () RMS per point, left images, px
    rms_right: jax.Array  # () RMS per point, right images, px
    per_view_rms: jax.Array  # (V, 2) RMS per point of each view [left, right], px
    covariance: jax.Array  # (24, 24) covariance of [intr_left, intr_right, rvec, T]
    converged: jax.Array  # () bool
    iterations: jax.Array  # () int
    degenerate: jax.Array  # () bool, boards nearly parallel in either camera


def pack(intrinsics_left, intrinsics_right, rvec, tvec, rvecs, tvecs):
    """Parameter vector (24 + 6V,)."""
    views = jnp.concatenate([rvecs, tvecs], axis=-1).ravel()
    return jnp.concatenate([intrinsics_left, intrinsics_right, rvec, tvec, views])


def unpack(x):
    """Inverse of ``pack``."""
    n = camera.INTRINSICS_SIZE
    poses = x[_N_CAMERA:].reshape(-1, camera.POSE_SIZE)
    return (x[:n], x[n : 2 * n], x[2 * n : 2 * n + 3], x[2 * n + 3 : _N_CAMERA], poses[:, :3],
            poses[:, 3:])


def _view_residuals(shared, pose, object_points, corners_left, corners_right):
    """One view's residuals (4N,) px, left then right: shared (24,) [intr_left, intr_right,
    rvec, tvec], pose (6,) the board in the left camera."""
    n = camera.INTRINSICS_SIZE
    left = camera.project(object_points, pose[:3], pose[3:], shared[:n]) - corners_left
    r = rotation.rodrigues_to_matrix(shared[2 * n : 2 * n + 3])
    cam = camera.transform(object_points, pose[:3], pose[3:]) @ r.T + shared[2 * n + 3 :]
    right = camera.project_camera_points(cam, shared[n : 2 * n]) - corners_right
    return jnp.concatenate([left.ravel(), right.ravel()])


# (V, 4N) residuals of ``pack``-ed x (S = 24 shared, P = 6 per view), block Jacobian, and
# their cost's gradient view by view
_view_blocks = least_squares.view_blocks(_view_residuals, _N_CAMERA, camera.POSE_SIZE,
                                         data_axes=(None, 0, 0))
_view_gradient = least_squares.view_gradient(_view_residuals, _N_CAMERA, camera.POSE_SIZE,
                                             data_axes=(None, 0, 0))


def residuals(x, object_points, corners_left, corners_right):
    """Reprojection residuals (2 * V * N * 2,) px: left views, then right views."""
    r = _view_blocks(x, object_points, corners_left, corners_right)  # (V, 4N)
    return jnp.swapaxes(r.reshape(r.shape[0], 2, -1), 0, 1).ravel()


def initial_relative_pose(rvecs_left, tvecs_left, rvecs_right, tvecs_right):
    """Relative pose (rvec (3,), tvec (3,)) from per-view board poses of both cameras."""
    rl = rotation.rodrigues_to_matrix(rvecs_left)
    rr = rotation.rodrigues_to_matrix(rvecs_right)
    r = rotation.nearest_rotation(jnp.mean(rr @ jnp.swapaxes(rl, -1, -2), axis=0))
    t = jnp.median(tvecs_right - tvecs_left @ r.T, axis=0)
    return rotation.matrix_to_rodrigues(r), t


def initial_parameters(object_points, corners_left, corners_right, image_size):
    """Closed-form start of the joint LM: (x0 (24 + 6V,) (see ``pack``), degenerate () bool,
    boards nearly parallel in either camera). Arguments as ``calibrate``."""
    both = jax.vmap(mono.initial_estimate, in_axes=(None, 0, None))(
        object_points, jnp.stack([corners_left, corners_right]), image_size)
    intrinsics, rvecs, tvecs, homographies = both
    rvec0, tvec0 = initial_relative_pose(rvecs[0], tvecs[0], rvecs[1], tvecs[1])
    angles = jax.vmap(mono.max_board_angle, in_axes=(0, None))(homographies, image_size)
    x0 = pack(intrinsics[0], intrinsics[1], rvec0, tvec0, rvecs[0], tvecs[0])
    return x0, jnp.any(angles < mono.MIN_BOARD_ANGLE_DEG)


@compiler_options.jit(static_argnames=("maxiter",))
def refine(x0, object_points, corners_left, corners_right, degenerate, *, maxiter=100):
    """Joint LM from initial parameters ``x0`` (24 + 6V,) (see ``pack``).

    object_points: (N, 3); corners_left, corners_right: (V, N, 2) px; degenerate: () bool
    carried into the result. Returns StereoCalibration.
    """
    result = least_squares.solve(residuals, x0, object_points, corners_left, corners_right,
                                 maxiter=maxiter, gradient_fn=_view_gradient)
    il, ir, rvec, tvec, rvecs, tvecs = unpack(result.params)
    sq = jnp.sum(result.residual.reshape((2,) + corners_left.shape) ** 2, axis=-1)  # (2, V, N)
    cov = least_squares.covariance(jax.lax.stop_gradient(result.residual), result.jtj,
                                   _N_CAMERA, view_size=camera.POSE_SIZE)
    return StereoCalibration(
        intrinsics_left=il,
        intrinsics_right=ir,
        rvec=rvec,
        R=rotation.rodrigues_to_matrix(rvec),
        T=tvec,
        rvecs=rvecs,
        tvecs=tvecs,
        rms=jnp.sqrt(jnp.mean(sq)),
        rms_left=jnp.sqrt(jnp.mean(sq[0])),
        rms_right=jnp.sqrt(jnp.mean(sq[1])),
        per_view_rms=jnp.sqrt(jnp.mean(sq, axis=-1)).T,
        covariance=cov,
        converged=result.converged,
        iterations=result.iterations,
        degenerate=degenerate,
    )


def _check_shapes(corners_left, corners_right):
    if corners_left.shape != corners_right.shape:
        raise ValueError(
            f"left and right views do not match: corners {corners_left.shape} vs "
            f"{corners_right.shape}"
        )


@compiler_options.jit(static_argnames=("maxiter",))
def calibrate(object_points, corners_left, corners_right, image_size, *, maxiter=100):
    """Calibrate a stereo pair from V views of a board seen by both cameras (one jitted
    function: closed-form start, joint LM).

    object_points: (N, 3) float64 board corners (z = 0), board units; corners_left,
    corners_right: (V, N, 2) float64 pixels, view i of both taken at the same time;
    image_size: (2,) [width, height] px (both cameras). Returns StereoCalibration.
    """
    _check_shapes(corners_left, corners_right)
    x0, degenerate = initial_parameters(object_points, corners_left, corners_right, image_size)
    return refine(x0, object_points, corners_left, corners_right, degenerate, maxiter=maxiter)


SAME_IMAGE_PX = 1e-3  # corners of a pair this close everywhere: one image given twice
MAX_DEPTH_ERROR = 0.1  # largest relative depth error of a board corner (see check_rig)
ROTATION_TOL = 1e-6  # |R^T R - I| and the test rig.rig_from_dict applies when reading R


def check_views(corners_left, corners_right, *, names=None):
    """Refuse pairs that are one image given for both cameras (ValueError naming them).

    corners_left, corners_right: (V, N, 2) float64 px; names: optional V pair names for the
    message. A pair is the same image twice when every corner agrees within ``SAME_IMAGE_PX``
    = 1e-3 px: ``chessboard.detect`` refines corners with cv2.cornerSubPix until a step is
    below 1e-3 px, so two exposures (two cameras, or one camera moved) never agree that
    closely, while one image detected twice agrees exactly.
    """
    gap = np.max(np.abs(np.asarray(corners_left) - np.asarray(corners_right)), axis=(1, 2))
    same = np.flatnonzero(gap < SAME_IMAGE_PX)
    if same.size:
        which = [str(names[i]) if names is not None else f"pair {i + 1}" for i in same[:3]]
        more = f" and {same.size - 3} more" if same.size > 3 else ""
        raise ValueError(
            f"the left and right images are the same in {same.size} of {len(gap)} pairs "
            f"({', '.join(which)}{more}): the board sits at the same pixels in both; give each "
            "camera's own images"
        )


def check_rig(result, object_points):
    """Refuse a result that is not a stereo rig (ValueError saying why).

    result: StereoCalibration with numpy leaves; object_points: (N, 3) board units.

    - R must be a rotation: finite, ``max |R^T R - I| <= ROTATION_TOL`` = 1e-6 and det R > 0,
      the test ``rig.rig_from_dict`` applies when ``jvtrack stereo track`` reads the file, so
      that what is written can be used.
    - The baseline must measure depth at the distance the board was shown. A point at depth Z
      seen with disparity d = f |T| / Z (f: the left camera's mean focal length, px) has the
      relative depth error sigma_Z / Z = sigma_d / d (differentiate Z = f |T| / d), where
      sigma_d = rms: the disparity is the difference of one coordinate in two images, each of
      variance rms^2 / 2 (rms is per point over both axes, as cv2.stereoCalibrate's). With Z
      the median distance of the board's center from the left camera over the views, a rig
      whose error ``rms Z / (f |T|)`` exceeds ``MAX_DEPTH_ERROR`` = 0.1 cannot place the board it
      was calibrated on to a tenth of its distance: the cameras coincide to the measurement's
      precision (the same camera twice, or cameras side by side far from the scene), and R, T
      are dominated by noise. The reading uses |T|, not its part across the line of sight.
    """
    r, t = np.asarray(result.R, np.float64), np.asarray(result.T, np.float64)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(t))):
        raise ValueError("stereo calibration failed: R or T is not finite")
    off = float(np.max(np.abs(r.T @ r - np.eye(3))))
    if off > ROTATION_TOL or np.linalg.det(r) <= 0:
        raise ValueError(f"stereo calibration failed: R is not a rotation (max |R^T R - I| "
                         f"{off:.3g}, det {np.linalg.det(r):.4f})")
    with jax.enable_x64(True):
        rl = np.asarray(rotation.rodrigues_to_matrix(jnp.asarray(result.rvecs, jnp.float64)))
    center = np.mean(np.asarray(object_points, np.float64), axis=0)
    depth = float(np.median(np.linalg.norm(rl @ center + result.tvecs, axis=-1)))
    focal = float(np.mean(result.intrinsics_left[:2]))
    baseline = float(np.linalg.norm(t))
    shift = focal * baseline / depth  # the disparity d, px
    error = float(result.rms) / shift if shift > 0 else np.inf
    if not error <= MAX_DEPTH_ERROR:
        raise ValueError(
            f"degenerate stereo pair: the baseline |T| = {baseline:.3g} is too short for boards "
            f"{depth:.3g} away (the board shifts {shift:.3g} px between the "
            f"cameras at RMS {float(result.rms):.3g} px: depth error {error:.3g} of the distance,"
            f" more than {MAX_DEPTH_ERROR}): are the two image sets from two cameras apart?"
        )


def calibrate_views(object_points, corners_left, corners_right, image_size, *, names=None,
                    maxiter=100):
    """Host-level entry point: float64 on, input checks, exceptions for bad input.

    Arguments as ``calibrate`` (array-like); names: optional V pair names used in messages.
    Returns StereoCalibration with numpy leaves. Raises ValueError for mismatched left/right
    views, fewer than 3 views, one image given for both cameras (``check_views``), degenerate
    boards, a non-finite result, or a result that is not a stereo rig (``check_rig``).
    """
    corners_left = np.asarray(corners_left, dtype=np.float64)
    corners_right = np.asarray(corners_right, dtype=np.float64)
    _check_shapes(corners_left, corners_right)
    if corners_left.ndim != 3 or corners_left.shape[0] < mono.MIN_VIEWS:
        raise ValueError(
            f"stereo calibration needs at least {mono.MIN_VIEWS} views with the board found in "
            f"both images, got {corners_left.shape[0] if corners_left.ndim == 3 else 0}"
        )
    check_views(corners_left, corners_right, names=names)
    with jax.enable_x64(True):
        result = calibrate(
            jnp.asarray(object_points, dtype=jnp.float64), jnp.asarray(corners_left),
            jnp.asarray(corners_right), jnp.asarray(image_size, dtype=jnp.float64),
            maxiter=maxiter)
        result = jax.tree_util.tree_map(np.asarray, result)
    if bool(result.degenerate):
        raise ValueError("degenerate views: all boards are nearly parallel in one camera")
    if not np.isfinite(result.rms):
        raise ValueError("stereo calibration failed: non-finite reprojection error")
    check_rig(result, object_points)
    return result
