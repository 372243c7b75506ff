"""Triangulation of matched points seen by two or more calibrated cameras.

Linear (DLT) estimate on undistorted normalized coordinates, then Levenberg-Marquardt on the
pixel reprojection error (3 unknowns per point, one ``lm.solve`` vmapped over points). Views
that do not see a point are masked with ``visible``. Cameras are OpenCV poses (world ->
camera) with ``camera`` intrinsics. Run under ``jax.enable_x64(True)`` with float64 inputs for
accuracy.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jvtrack.calibration import camera, compiler_options, least_squares, lm, rotation


class Triangulation(NamedTuple):
    """Triangulated points. N points, V views."""

    points: jax.Array  # (N, 3) world coordinates
    rms: jax.Array  # (N,) RMS reprojection error over the visible views, px
    converged: jax.Array  # (N,) bool
    linear: jax.Array  # (N, 3) the DLT estimate the LM started from


def linear(xy, rotations, translations, visible):
    """DLT triangulation of one point.

    xy: (V, 2) undistorted normalized coordinates; rotations: (V, 3, 3); translations: (V, 3);
    visible: (V,) bool/float weights. Returns (3,) world point (homogeneous least squares,
    smallest right singular vector; needs two visible views).
    """
    p = jnp.concatenate([rotations, translations[:, :, None]], axis=-1)  # (V, 3, 4)
    rows = jnp.concatenate(
        [xy[:, :1] * p[:, 2] - p[:, 0], xy[:, 1:] * p[:, 2] - p[:, 1]], axis=0
    )  # (2V, 4)
    w = jnp.concatenate([visible, visible]).astype(rows.dtype)
    rows = rows * w[:, None]
    h = least_squares.null_vector(rows)
    return h[:3] / h[3]


def reprojection_residuals(point, uv, intrinsics, rvecs, tvecs, visible):
    """(2V,) px residuals of one point (3,) in V views; masked views give 0."""
    proj = jax.vmap(lambda i, r, t: camera.project(point[None], r, t, i)[0])(
        intrinsics, rvecs, tvecs
    )
    return ((proj - uv) * visible[:, None].astype(uv.dtype)).ravel()


@compiler_options.jit(static_argnames=("maxiter",))
def triangulate(uv, intrinsics, rvecs, tvecs, *, visible=None, maxiter=20):
    """Triangulate N points observed in V >= 2 calibrated views.

    uv: (V, N, 2) observed pixels; intrinsics: (V, 9); rvecs, tvecs: (V, 3) OpenCV poses;
    visible: optional (V, N) bool, which views see each point (default all). Returns
    Triangulation. Differentiable (reverse mode) w.r.t. uv and the camera parameters.
    """
    if uv.ndim != 3 or uv.shape[0] < 2 or intrinsics.shape != (uv.shape[0], 9):
        raise ValueError(
            f"triangulate: expected uv (V >= 2, N, 2) and intrinsics (V, 9), got {uv.shape} "
            f"and {intrinsics.shape}"
        )
    if visible is None:
        visible = jnp.ones(uv.shape[:2], bool)
    xy = jax.vmap(camera.undistort_points)(uv, intrinsics)  # (V, N, 2)
    rotations = rotation.rodrigues_to_matrix(rvecs)
    start = jax.vmap(linear, in_axes=(1, None, None, 1))(xy, rotations, tvecs, visible)

    def refine(x0, uv_n, vis_n):
        return lm.solve(
            reprojection_residuals, x0, uv_n, intrinsics, rvecs, tvecs, vis_n,
            maxiter=maxiter,
        )

    result = jax.vmap(refine, in_axes=(0, 1, 1))(start, uv, visible)
    count = jnp.maximum(jnp.sum(visible, axis=0), 1)
    return Triangulation(
        points=result.params,
        rms=jnp.sqrt(2.0 * result.cost / count),
        converged=result.converged,
        linear=start,
    )
