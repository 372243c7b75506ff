"""Mono calibration: cv2.calibrateCamera on the shared OpenCV set, synthetic recovery, vmap,
implicit-diff gradients, degenerate and too-few views."""

import glob

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from jvtrack.calibration import camera, chessboard, mono

BOARD = chessboard.Board(9, 6, 1.0)
SIZE = (640, 480)
TRUE = np.array([540.0, 530.0, 331.0, 246.0, -0.25, 0.08, 0.001, -0.0015, -0.01])


pytestmark = pytest.mark.usefixtures("float64")


def synthetic_views(board, intrinsics, num_views, *, seed, noise=0.0, tilt=0.5):
    """Corners (V, N, 2) of ``board`` seen from random tilted poses about 8-14 squares away."""
    rng = np.random.default_rng(seed)
    k, d = camera.to_opencv(np.asarray(intrinsics))
    k, d = np.asarray(k), np.asarray(d)
    obj = board.object_points()
    center = obj.mean(axis=0)
    views = []
    for _ in range(num_views):
        rvec = np.r_[rng.uniform(-tilt, tilt, 2), rng.uniform(-0.3, 0.3)]
        r = cv2.Rodrigues(rvec)[0]
        tvec = -r @ center + np.r_[rng.uniform(-1.5, 1.5, 2), rng.uniform(8, 14)] * board.square
        uv = cv2.projectPoints(obj, rvec, tvec, k, d)[0][:, 0]
        views.append(uv + noise * rng.normal(size=uv.shape))
    return np.stack(views)


@pytest.fixture(scope="module")
def shared_detections(shared_data):
    data = shared_data("calibration", "opencv_stereo_9x6")
    return {
        side: chessboard.detect(sorted(glob.glob(str(data / f"{side}*.jpg"))), BOARD)
        for side in ("left", "right")
    }


@pytest.mark.parametrize("side", ["left", "right"])
def test_shared_set_matches_cv2(shared_detections, side):
    det = shared_detections[side]
    assert det.failed == [] and det.corners.shape == (13, 54, 2)
    obj = BOARD.object_points()
    ours = mono.calibrate_views(obj, det.corners, det.image_size)
    rms, k, d, _, _ = cv2.calibrateCamera(
        [obj.astype(np.float32)] * len(det.corners),
        [c.astype(np.float32)[:, None] for c in det.corners],
        det.image_size,
        None,
        None,
    )
    assert bool(ours.converged)
    assert abs(ours.rms - rms) <= 0.01 * rms
    ref = np.array([k[0, 0], k[1, 1], k[0, 2], k[1, 2]])
    np.testing.assert_allclose(ours.intrinsics[:4], ref, rtol=5e-3)
    # Same cost, same optimum: in fact agreement is far tighter than the target.
    np.testing.assert_allclose(ours.intrinsics[:4], ref, rtol=1e-6)
    np.testing.assert_allclose(ours.intrinsics[4:], d.ravel(), atol=1e-5)
    std = np.sqrt(np.diag(ours.covariance))
    assert np.all(np.isfinite(std)) and 0.05 < std[0] < 10.0  # px


def test_synthetic_recovers_known_parameters():
    corners = synthetic_views(BOARD, TRUE, 13, seed=0)  # the shared set's shape: no recompile
    result = mono.calibrate_views(BOARD.object_points(), corners, SIZE)
    np.testing.assert_allclose(result.intrinsics, TRUE, rtol=1e-6, atol=1e-8)
    assert result.rms < 1e-6 and bool(result.converged)
    init, _, _, _ = jax.jit(mono.initial_estimate)(
        jnp.asarray(BOARD.object_points()), jnp.asarray(corners), jnp.asarray(SIZE, dtype=float)
    )
    np.testing.assert_allclose(
        np.asarray(init[:4]), TRUE[:4], rtol=0.15
    )  # Zhang ignores distortion


SMALL = chessboard.Board(5, 4, 1.0)


def _small_problem(seed, noise=0.2):
    corners = synthetic_views(SMALL, TRUE, 5, seed=seed, noise=noise, tilt=0.7)
    return jnp.asarray(SMALL.object_points()), jnp.asarray(corners), jnp.asarray(SIZE, dtype=float)


def test_vmap_over_independent_problems():
    problems = [_small_problem(seed) for seed in (1, 2, 3)]
    obj, size = problems[0][0], problems[0][2]
    corners = jnp.stack([p[1] for p in problems])
    batched = jax.jit(jax.vmap(mono.calibrate, in_axes=(None, 0, None)))(obj, corners, size)
    for i, (_, c, _) in enumerate(problems):
        single = mono.calibrate(obj, c, size)
        np.testing.assert_allclose(
            np.asarray(batched.intrinsics[i]), np.asarray(single.intrinsics), rtol=1e-6, atol=1e-7
        )
        assert bool(batched.converged[i])


def test_gradients_wrt_observations_implicit_diff():
    obj, corners, size = _small_problem(4)

    def focal_and_center(c):
        return mono.calibrate(obj, c, size).intrinsics[:4]

    # eps 3e-3 px: this small problem is ill-conditioned (k3 is barely observable), so its
    # optimum is only accurate to ~1e-6 px in float64 and smaller steps measure that noise.
    check_grads(
        focal_and_center, (corners,), order=1, modes=("rev",), eps=3e-3, atol=1e-4, rtol=1e-4
    )
    # Against central finite differences on one corner coordinate.
    _, vjp = jax.vjp(focal_and_center, corners)
    (grad,) = vjp(jnp.array([1.0, 0.0, 0.0, 0.0]))
    eps = 3e-3
    bump = jnp.zeros_like(corners).at[2, 7, 0].set(eps)
    fd = (focal_and_center(corners + bump)[0] - focal_and_center(corners - bump)[0]) / (2 * eps)
    np.testing.assert_allclose(float(grad[2, 7, 0]), float(fd), rtol=1e-4)
    assert np.all(np.isfinite(np.asarray(grad)))


def test_degenerate_parallel_boards_raise():
    # Boards all parallel to each other (in-plane rotations and shifts only).
    rng = np.random.default_rng(5)
    k = np.array([[540.0, 0, 331.0], [0, 530.0, 246.0], [0, 0, 1]])
    obj = BOARD.object_points()
    views = []
    for _ in range(13):
        rvec = np.r_[0.0, 0.0, rng.uniform(-0.5, 0.5)]
        tvec = np.r_[rng.uniform(-5, 0, 2), rng.uniform(10, 14)]
        views.append(cv2.projectPoints(obj, rvec, tvec, k, np.zeros(5))[0][:, 0])
    with pytest.raises(ValueError, match="degenerate views.*parallel"):
        mono.calibrate_views(obj, np.stack(views), SIZE)


def test_too_few_views_and_bad_shapes_raise():
    corners = synthetic_views(SMALL, TRUE, 2, seed=6)
    with pytest.raises(ValueError, match="at least 3 views"):
        mono.calibrate_views(SMALL.object_points(), corners, SIZE)
    with pytest.raises(ValueError, match="corners"):
        mono.calibrate(jnp.asarray(SMALL.object_points()), jnp.zeros((4, 7, 2)), jnp.ones(2))
