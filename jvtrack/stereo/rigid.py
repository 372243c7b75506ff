"""The holder's LED triangle fitted to both images: the LEDs as one rigid body.

The holder is rigid, and the pipeline learns its triangle's sides while tracking, so three
LEDs seen by two cameras have 6 unknowns (the holder's pose), not the 9 that triangulating
each LED on its own estimates. ``fit`` finds the pose of the learned triangle whose
projections are nearest to the detected centers, in squared pixels over both cameras: the
maximum-likelihood pose for equal, independent errors of the centers, as an optical tracker
fits its tool's marker geometry to what both cameras see. It starts from the triangle laid
on the triangulated LEDs (``place``) and takes a fixed number of Gauss-Newton steps.

Triangulating first and fitting the triangle to the 3-D points in mm would weigh every
direction alike, while a stereo rig's depth is several times less certain than the rest; the
fit in the images weighs each direction by what the centers tell about it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jvtrack.calibration import rotation
from jvtrack.stereo import tip


def triangle(sides):
    """A triangle (..., 3, 3) [red, green, blue] with sides (..., 3) |r - g|, |g - b|,
    |b - r|, centered in the z = 0 plane and oriented so that its (7.5) normal is +z. Sides
    that break the triangle inequality give the flat triangle nearest them."""
    a, b, c = sides[..., 0], sides[..., 1], sides[..., 2]
    x = (a * a + c * c - b * b) / (2.0 * a)  # blue's foot on red -> green
    y = jnp.sqrt(jnp.maximum(c * c - x * x, 0.0))
    zero = jnp.zeros_like(a)
    pts = jnp.stack([jnp.stack([zero, zero, zero], -1), jnp.stack([a, zero, zero], -1),
                     jnp.stack([x, y, zero], -1)], -2)
    return pts - jnp.mean(pts, axis=-2, keepdims=True)


def place(leds, sides):
    """The triangle (..., 3, 3) of sides (..., 3) nearest the LEDs (..., 3, 3) in the sum of
    squared distances among those with the LEDs' center (7.4) and (7.5) normal: laid in their
    plane and turned about the normal by the 2-D Procrustes angle, atan2(sum q x p, sum q . p)
    over the model's and the LEDs' in-plane coordinates q_i, p_i. For three points this is the
    unconstrained rigid least-squares fit (Kabsch), except for nearly collinear LEDs, where
    that one may flip the triangle over."""
    rot, c = tip.holder_frame(leds)
    p = jnp.einsum("...ji,...kj->...ki", rot, leds - c[..., None, :])[..., :2]
    q = triangle(sides)[..., :2]
    cross = jnp.sum(q[..., 0] * p[..., 1] - q[..., 1] * p[..., 0], axis=-1)
    dot = jnp.sum(q[..., 0] * p[..., 0] + q[..., 1] * p[..., 1], axis=-1)
    angle = jnp.arctan2(cross, dot)
    cos, sin = jnp.cos(angle)[..., None], jnp.sin(angle)[..., None]
    turned = jnp.stack([cos * q[..., 0] - sin * q[..., 1], sin * q[..., 0] + cos * q[..., 1]],
                       -1)
    return c[..., None, :] + jnp.einsum("...ij,...kj->...ki", rot[..., :, :2], turned)


def image_residuals(leds, xy, R, T, focal):
    """(12,) px: the projections of the LEDs (3, 3) (left camera frame) minus their centers
    xy (2, 3, 2) [camera, LED, (x, y)] in undistorted normalized coordinates, times the
    focal lengths focal (2, 2) [camera, (fx, fy)]; R (3, 3), T (3,): left -> right."""
    cams = jnp.stack([leds, leds @ R.T + T])  # (2, 3, 3)
    proj = cams[..., :2] / cams[..., 2:]
    return ((proj - xy) * focal[:, None, :]).ravel()


def fit(leds, xy, R, T, focal, sides, *, steps=2):
    """The triangle of sides (3,) at the pose that best explains both images.

    leds: (3, 3) triangulated LEDs, left camera frame (the start: ``place``); xy, R, T,
    focal: as ``image_residuals``. Each Gauss-Newton step turns the triangle about its center
    by a rotation vector w and moves it by t, (w, t) minimizing the linearized
    ``image_residuals``. Returns (3, 3) in the left camera frame; non-finite inputs give
    non-finite outputs.
    """

    def moved(points, delta):
        c = jnp.mean(points, axis=0)
        return (points - c) @ rotation.rodrigues_to_matrix(delta[:3]).T + c + delta[3:]

    def step(points, _):
        res = lambda d: image_residuals(moved(points, d), xy, R, T, focal)  # noqa: E731
        zero = jnp.zeros(6, points.dtype)
        r, jac = res(zero), jax.jacfwd(res)(zero)
        jtj = jac.T @ jac
        damping = 1e-9 * jnp.trace(jtj) * jnp.eye(6, dtype=jtj.dtype)  # only against rank loss
        return moved(points, jnp.linalg.solve(jtj + damping, -jac.T @ r)), None

    points, _ = jax.lax.scan(step, place(leds, sides), None, length=steps)
    return points
