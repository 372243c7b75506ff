"""Synthetic BAL problems: a random street-like scene seen by a row of BAL cameras.

The cameras stand on a line (spacing 1 along world x, small random rotations and heights) and
look along world +y; each point lies in front of a run of consecutive cameras (its track, 2 to
6 long, 4 on average, as ladybug's 4.1) and is observed by all of them. So the reduced camera
system is banded, as in a real sequence, and the problem grows linearly with the cameras.
Observations get Gaussian pixel noise, a small fraction of them a gross error (outliers), and
the initial values are the true ones perturbed. Host-side data generation in numpy; the
projection and the rotations are ``bal``'s and ``rotation``'s (evaluated in float64).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.calibration import bal, rotation
from jvtrack.calibration.bal import BALProblem

# ladybug-49-7776: 49 cameras, 7,776 points, 31,843 observations
LADYBUG_CAMERAS, LADYBUG_POINTS = 49, 7776


class SyntheticBAL(NamedTuple):
    problem: BALProblem  # perturbed initial cameras and points, noisy observations
    cameras: np.ndarray  # (C, 9) true cameras
    points: np.ndarray  # (P, 3) true points
    outliers: np.ndarray  # (M,) bool observations given a gross error


def _rotations(rvec):
    """(N, 3) Rodrigues vectors -> (N, 3, 3) float64 numpy rotations (``rotation``'s, in x64)."""
    with jax.enable_x64(True):
        return np.asarray(rotation.rodrigues_to_matrix(jnp.asarray(rvec, jnp.float64)))


def _rodrigues(matrices):
    """(N, 3, 3) rotations -> (N, 3) float64 numpy Rodrigues vectors (``rotation``'s, in x64)."""
    with jax.enable_x64(True):
        return np.asarray(rotation.matrix_to_rodrigues(jnp.asarray(matrices, jnp.float64)))


def _pixels(cameras, points, cam_idx, pt_idx):
    """The BAL model (``bal.observe``, in x64) of every observation: (M, 2) float64 numpy px."""
    with jax.enable_x64(True):
        return np.asarray(bal.observe(jnp.asarray(cameras, jnp.float64),
                                      jnp.asarray(points, jnp.float64), cam_idx, pt_idx).pixels)


def _bal_cameras(rng, rotations, centers):
    """(C, 9) BAL cameras [rodrigues, t = -R c, f, k1, k2] from rotations (C, 3, 3) and centers
    (C, 3), with random intrinsics (f about 500 px, mild barrel distortion)."""
    num_cameras = len(centers)
    return np.concatenate([
        _rodrigues(rotations), -np.einsum("cij,cj->ci", rotations, centers),
        rng.normal(500.0, 20.0, (num_cameras, 1)), rng.normal(-0.05, 0.01, (num_cameras, 1)),
        rng.normal(0.01, 0.002, (num_cameras, 1))], axis=1)


def synthetic_bal(num_cameras, num_points, *, noise_px=0.5, outlier_fraction=1e-3,
                  outlier_px=30.0, seed=0) -> SyntheticBAL:
    """A random BAL problem (module docstring).

    Args:
      num_cameras: C >= 6 cameras; num_points: P points.
      noise_px: standard deviation of the pixel noise; outlier_fraction: fraction of the
        observations displaced by a uniform error of up to ``outlier_px`` pixels per axis.
      seed: numpy random seed.
    Returns:
      SyntheticBAL: the problem (float64 cameras (C, 9) [rodrigues, t, f, k1, k2], points
      (P, 3), int32 cam_idx, pt_idx (M,), obs (M, 2)) starting from perturbed values, the true
      cameras and points, and the outlier mask. M is about 4 P.
    Raises:
      ValueError for fewer than 6 cameras or no points.
    """
    if num_cameras < 6 or num_points < 1:
        raise ValueError(f"need at least 6 cameras and 1 point, got {num_cameras}, {num_points}")
    rng = np.random.default_rng(seed)
    # camera k at (k, small height, 0), looking along +y: camera -z = world +y
    base = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    tilt = _rotations(rng.normal(0.0, 0.02, (num_cameras, 3)))
    rotations = tilt @ base
    centers = np.stack([np.arange(num_cameras, dtype=float), np.zeros(num_cameras),
                        rng.normal(0.0, 0.05, num_cameras)], axis=-1)
    cameras = _bal_cameras(rng, rotations, centers)

    length = rng.integers(2, 7, num_points)  # track lengths 2..6
    first = rng.integers(0, num_cameras - length + 1)
    middle = first + 0.5 * (length - 1)
    depth = rng.uniform(4.0, 12.0, num_points)
    points = np.stack([middle + rng.uniform(-0.3, 0.3, num_points) * depth / 4.0, depth,
                       rng.uniform(-0.4, 0.4, num_points) * depth], axis=-1)
    pt_idx = np.repeat(np.arange(num_points), length)
    cam_idx = np.repeat(first, length) + (np.arange(len(pt_idx))
                                          - np.repeat(np.cumsum(length) - length, length))
    return _observed(rng, cameras, rotations, centers, points, cam_idx, pt_idx, depth / 4.0,
                     noise_px, outlier_fraction, outlier_px)


def _observed(rng, cameras, rotations, centers, points, cam_idx, pt_idx, point_scale, noise_px,
              outlier_fraction, outlier_px) -> SyntheticBAL:
    """The noisy observations of the true scene and the perturbed start (numpy).

    cameras (C, 9), rotations (C, 3, 3), centers (C, 3): the true cameras; points (P, 3);
    cam_idx, pt_idx (M,); point_scale (P,): each point's perturbation in units of 0.02 m.
    """
    num_cameras = len(cameras)
    obs = _pixels(cameras, points, cam_idx, pt_idx) + rng.normal(0.0, noise_px, (len(pt_idx), 2))
    outliers = rng.random(len(pt_idx)) < outlier_fraction
    obs[outliers] += rng.uniform(-outlier_px, outlier_px, (int(outliers.sum()), 2))

    start_cameras = cameras.copy()
    start_rotations = _rotations(rng.normal(0.0, 2e-3, (num_cameras, 3))) @ rotations
    start_cameras[:, :3] = _rodrigues(start_rotations)
    # t = -R c from the perturbed R and the true center (perturbing R alone would move a camera
    # at distance d from the origin by about 2e-3 d: metres at d in the thousands), then noise
    start_cameras[:, 3:6] = (-np.einsum("cij,cj->ci", start_rotations, centers)
                             + rng.normal(0.0, 0.02, (num_cameras, 3)))
    start_cameras[:, 6] *= 1.0 + rng.normal(0.0, 0.01, num_cameras)
    start_points = points + rng.normal(0.0, 0.02, points.shape) * point_scale[:, None]
    problem = BALProblem(start_cameras, start_points, np.asarray(cam_idx, np.int32),
                         np.asarray(pt_idx, np.int32), obs)
    return SyntheticBAL(problem, cameras, points, outliers)


def synthetic_collection(num_cameras, num_points, *, mean_track=4.7, noise_px=0.5,
                         outlier_fraction=1e-3, outlier_px=30.0, seed=0) -> SyntheticBAL:
    """A random BAL problem like a community photo collection (BAL's Trafalgar, Dubrovnik).

    The cameras stand on an arc of 120 degrees around one scene (6 to 10 m from its center,
    random heights) and look at its center; the points fill a ball of radius 3 m. Each point
    has a viewing direction on the arc and is seen by the cameras nearest it in angle, with a
    random jitter, so that the camera graph is clustered but not banded; its track length is
    ``1 + geometric`` (at least 2, mean ``mean_track``, a long tail, as in real collections:
    Trafalgar-93's mean is 4.7). Noise, outliers and the perturbed start as ``synthetic_bal``.

    Args:
      num_cameras: C >= 6; num_points: P; mean_track: > 2 mean observations per point (capped at
        C); the rest as ``synthetic_bal``.
    Returns:
      SyntheticBAL (``synthetic_bal``'s fields); M is about ``mean_track * P``.
    Raises:
      ValueError for fewer than 6 cameras, no points or ``mean_track <= 2``.
    """
    if num_cameras < 6 or num_points < 1 or not mean_track > 2:
        raise ValueError(f"need at least 6 cameras, 1 point and a mean track over 2, got "
                         f"{num_cameras}, {num_points}, {mean_track}")
    rng = np.random.default_rng(seed)
    angle = rng.uniform(-np.pi / 3, np.pi / 3, num_cameras)
    radius = rng.uniform(6.0, 10.0, num_cameras)
    centers = np.stack([radius * np.sin(angle), -radius * np.cos(angle),
                        rng.normal(0.0, 0.5, num_cameras)], axis=-1)
    # camera z = from the scene center to the camera (BAL cameras look along -z), x horizontal
    z = centers / np.linalg.norm(centers, axis=1, keepdims=True)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    rotations = (_rotations(rng.normal(0.0, 0.02, (num_cameras, 3)))
                 @ np.stack([x, np.cross(z, x), z], axis=1))
    cameras = _bal_cameras(rng, rotations, centers)

    direction = rng.normal(0.0, 1.0, (num_points, 3))
    points = (direction / np.linalg.norm(direction, axis=1, keepdims=True)
              * 3.0 * rng.random((num_points, 1)) ** (1.0 / 3.0))
    view = rng.uniform(-np.pi / 3, np.pi / 3, num_points)
    closeness = (np.abs(angle[None, :] - view[:, None])
                 + rng.exponential(0.3, (num_points, num_cameras)))
    rank = np.argsort(np.argsort(closeness, axis=1), axis=1)
    length = np.minimum(1 + rng.geometric(1.0 / (mean_track - 1.0), num_points), num_cameras)
    pt_idx, cam_idx = np.nonzero(rank < length[:, None])
    return _observed(rng, cameras, rotations, centers, points, cam_idx, pt_idx,
                     np.full(num_points, 4.0), noise_px, outlier_fraction, outlier_px)
