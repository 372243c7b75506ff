"""Registration (dissertation 7.3.1): a camera's pose from ground control points, and the
transform between two frames from matched 3D points.

``register_camera`` solves for the exterior orientation (omega, phi, kappa, X_L, Y_L, Z_L) of a
calibrated camera from >= 4 points with known world coordinates (the operating table's
fiducials) by LM on the collinearity equations (3.20), extended with the lens distortion and
separate fx, fy of ``camera``: residuals are pixel differences, so the optimum is the one of
``cv2.solvePnP(..., SOLVEPNP_ITERATIVE)``. Initial value: for coplanar points the pose from the
plane-to-image homography, otherwise the DLT projection matrix (needs >= 6 points); the choice
is made with ``jnp.where`` from the points' flatness. 4 or 5 non-coplanar points need ``init``.

``rigid_transform`` is the closed-form least-squares (Umeyama) fit of ``target ~ s R source +
t``, optionally with the scale s.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jvtrack.calibration import camera, compiler_options, least_squares, lm, mono, rotation

_FLAT = 1e-6  # smallest/largest singular value of centered points below this: coplanar


class CameraPose(NamedTuple):
    """A camera's exterior orientation in the world frame."""

    opk: jax.Array  # (3,) omega, phi, kappa of M (3.19), rad
    center: jax.Array  # (3,) projection center (X_L, Y_L, Z_L), world units
    rvec: jax.Array  # (3,) the same pose as OpenCV world -> camera Rodrigues vector
    tvec: jax.Array  # (3,) OpenCV world -> camera translation
    rms: jax.Array  # () RMS reprojection error per point, px
    converged: jax.Array  # () bool
    iterations: jax.Array  # () int


def collinearity_residuals(x, world_points, image_points, intrinsics):
    """Pixel residuals (2N,) of the collinearity equations for x = [opk (3), center (3)].

    The photo coordinates of 3.20 with f = 1 and zero principal point are normalized
    coordinates with y up; flipped to OpenCV's y down, distorted and scaled by fx, fy, cx, cy.
    """
    photo = camera.collinearity(
        world_points, x[:3], x[3:], focal=1.0, principal=jnp.zeros(2, x.dtype)
    )
    xy = photo * jnp.array([1.0, -1.0], x.dtype)
    uv = camera.normalized_to_pixel(camera.distort(xy, intrinsics[4:]), intrinsics)
    return (uv - image_points).ravel()


def _initial_pose(world_points, xy):
    """OpenCV (R, t) from world points (N, 3) and undistorted normalized points (N, 2)."""
    mean = jnp.mean(world_points, axis=0)
    _, sv, vt = jnp.linalg.svd(world_points - mean, full_matrices=False)
    flat = sv[2] < _FLAT * sv[0]
    vt = vt.at[2].multiply(jnp.sign(jnp.linalg.det(vt)))  # a proper rotation
    # Coplanar: plane frame (e1, e2 in-plane, e3 normal), homography plane -> image.
    plane = (world_points - mean) @ vt.T
    h = mono.homography(plane[:, :2], xy)
    rvec_p, t_p = mono.pose_from_homography(h, jnp.eye(3, dtype=xy.dtype))
    r_p = rotation.rodrigues_to_matrix(rvec_p) @ vt  # world offsets -> plane -> camera
    t_plane = t_p - r_p @ mean
    # General: DLT of the 3x4 projection in normalized coordinates, world points centered and
    # scaled to unit RMS distance for conditioning.
    spread = jnp.sqrt(jnp.mean(jnp.sum((world_points - mean) ** 2, axis=-1)))
    unscale = jnp.eye(4, dtype=xy.dtype).at[:3, :3].divide(spread).at[:3, 3].set(-mean / spread)
    xh = jnp.concatenate([(world_points - mean) / spread, jnp.ones_like(world_points[:, :1])], -1)
    zero = jnp.zeros_like(xh)
    rows_u = jnp.concatenate([xh, zero, -xy[:, :1] * xh], axis=-1)
    rows_v = jnp.concatenate([zero, xh, -xy[:, 1:] * xh], axis=-1)
    a = jnp.concatenate([rows_u, rows_v], axis=0)
    p = least_squares.null_vector(a).reshape(3, 4) @ unscale
    scale = jnp.cbrt(jnp.linalg.det(p[:, :3]))
    p = p / scale
    r_g = rotation.nearest_rotation(p[:, :3])
    t_g = p[:, 3]
    r = jnp.where(flat, r_p, r_g)
    t = jnp.where(flat, t_plane, t_g)
    return r, t


@compiler_options.jit(static_argnames=("maxiter",))
def register_camera(world_points, image_points, intrinsics, *, init=None, maxiter=50):
    """Camera pose in the world frame from ground control points.

    world_points: (N, 3) float64 world coordinates (N >= 4); image_points: (N, 2) observed
    pixels; intrinsics: (9,) calibrated camera; init: optional (6,) [opk, center] initial
    exterior orientation (required for 4-5 non-coplanar points). Returns CameraPose.
    """
    if world_points.shape[0] < 4 or image_points.shape != (world_points.shape[0], 2):
        raise ValueError(
            f"register_camera: need >= 4 points with (N, 3) world and (N, 2) image coordinates, "
            f"got {world_points.shape} and {image_points.shape}"
        )
    if init is None:
        r, t = _initial_pose(world_points, camera.undistort_points(image_points, intrinsics))
        opk, center = rotation.opencv_to_opk(r, t)
        init = jnp.concatenate([opk, center])
    result = lm.solve(
        collinearity_residuals, init, world_points, image_points, intrinsics,
        maxiter=maxiter,
    )
    opk, center = result.params[:3], result.params[3:]
    r, tvec = rotation.opk_to_opencv(opk, center)
    return CameraPose(
        opk=opk,
        center=center,
        rvec=rotation.matrix_to_rodrigues(r),
        tvec=tvec,
        rms=jnp.sqrt(2.0 * result.cost / world_points.shape[0]),
        converged=result.converged,
        iterations=result.iterations,
    )


class RigidTransform(NamedTuple):
    """``target ~ scale * R @ source + t``."""

    R: jax.Array  # (3, 3) rotation
    t: jax.Array  # (3,) translation, target units
    scale: jax.Array  # () scale (1 for a rigid fit)
    rms: jax.Array  # () RMS of the 3D residual distances, target units


@compiler_options.jit(static_argnames=("with_scale",))
def rigid_transform(source, target, *, with_scale=False):
    """Least-squares rigid (or similarity) transform between matched points (Umeyama 1991).

    source, target: (N, 3) matched points in two frames, N >= 3 not collinear. With
    ``with_scale`` the scale is estimated too. Returns RigidTransform (``T_target_source``).
    """
    ms, mt = jnp.mean(source, axis=0), jnp.mean(target, axis=0)
    s, t = source - ms, target - mt
    cov = t.T @ s / source.shape[0]
    u, sv, vt = jnp.linalg.svd(cov)
    d = jnp.sign(jnp.linalg.det(u @ vt))
    fix = jnp.array([1.0, 1.0, 0.0], source.dtype) + jnp.array([0.0, 0.0, 1.0], source.dtype) * d
    r = (u * fix) @ vt
    var = jnp.mean(jnp.sum(s**2, axis=-1))
    scale = jnp.sum(sv * fix) / var if with_scale else jnp.ones((), source.dtype)
    trans = mt - scale * r @ ms
    resid = target - (scale * source @ r.T + trans)
    return RigidTransform(
        R=r, t=trans, scale=scale, rms=jnp.sqrt(jnp.mean(jnp.sum(resid**2, axis=-1)))
    )
