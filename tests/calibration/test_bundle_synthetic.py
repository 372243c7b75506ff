"""Bundle adjustment on synthetic BAL problems (no shared data), a row of cameras and a photo
collection: both Schur solvers reach the optimum (a cost at or below that of the true scene),
at the noise level."""
import jax
import numpy as np
import pytest

from jvtrack.calibration import bal, bal_synthetic, rotation
from jvtrack.calibration.bundle import TERMINATIONS, bundle_adjust


@pytest.fixture(scope="module")
def row():
    return bal_synthetic.synthetic_bal(8, 150, noise_px=0.5, outlier_fraction=0.0, seed=1)


@pytest.fixture(scope="module")
def collection():
    return bal_synthetic.synthetic_collection(10, 150, noise_px=0.5, outlier_fraction=0.0,
                                              seed=1)


def _pixels(cameras, points, problem):
    with jax.enable_x64(True):
        return np.asarray(bal.observe(cameras, points, problem.cam_idx, problem.pt_idx).pixels)


def _rotations(rvecs):
    with jax.enable_x64(True):
        return np.asarray(rotation.rodrigues_to_matrix(rvecs))


def _cost(cameras, points, problem):
    return 0.5 * np.sum((_pixels(cameras, points, problem) - problem.obs) ** 2)


def test_generator_shapes_and_truth(row):
    scene, problem = row, row.problem
    m = len(problem.obs)
    assert problem.cameras.shape == (8, 9) and problem.points.shape == (150, 3)
    assert 2 * 150 <= m <= 6 * 150 and problem.cam_idx.shape == problem.pt_idx.shape == (m,)
    # every observation is of a point in front of its camera, noise 0.5 px around the truth
    truth = _pixels(scene.cameras, scene.points, problem)
    assert np.std(problem.obs - truth) == pytest.approx(0.5, rel=0.1)
    assert _cost(problem.cameras, problem.points, problem) > 10 * _cost(
        scene.cameras, scene.points, problem)
    with pytest.raises(ValueError, match="at least 6 cameras"):
        bal_synthetic.synthetic_bal(5, 10)


def test_collection_is_clustered_with_long_tracks(collection):
    problem = collection.problem
    m = len(problem.obs)
    tracks = np.bincount(problem.pt_idx, minlength=150)
    assert problem.cameras.shape == (10, 9) and problem.points.shape == (150, 3)
    assert tracks.min() >= 2 and tracks.max() == 10  # the long tail reaches the cap, C
    assert 3.7 < m / 150 < 5.7  # mean 4.7 (a little less for the cap)
    assert len(set(zip(problem.cam_idx, problem.pt_idx))) == m  # one view of a point per camera
    # clustered: on 40 cameras, those that share a point stand closer on the arc (6-10 m from
    # the scene's center) than cameras at random (measured: 0.21 against 0.68 rad)
    wide = bal_synthetic.synthetic_collection(40, 300, seed=1)
    rotations = _rotations(wide.cameras[:, :3])
    centers = -np.einsum("cji,cj->ci", rotations, wide.cameras[:, 3:6])
    distance = np.hypot(centers[:, 0], centers[:, 1])
    assert np.all((distance > 6) & (distance < 10))
    angle = np.arctan2(centers[:, 0], -centers[:, 1])
    cam_idx, pt_idx = wide.problem.cam_idx, wide.problem.pt_idx
    sharing = np.abs(angle[cam_idx[1:]] - angle[cam_idx[:-1]])[pt_idx[1:] == pt_idx[:-1]]
    assert np.mean(sharing) < 0.5 * np.mean(np.abs(angle[:, None] - angle[None, :]))
    # every point in front of each camera that sees it, 0.5 px noise around the truth
    rotations = _rotations(collection.cameras[problem.cam_idx, :3])
    depth = (np.einsum("mij,mj->mi", rotations, collection.points[problem.pt_idx])
             + collection.cameras[problem.cam_idx, 3:6])[:, 2]
    assert np.all(depth < -1.0)  # BAL cameras look along -z
    truth = _pixels(collection.cameras, collection.points, problem)
    assert np.std(problem.obs - truth) == pytest.approx(0.5, rel=0.1)
    with pytest.raises(ValueError, match="mean track over 2"):
        bal_synthetic.synthetic_collection(10, 10, mean_track=2.0)


@pytest.mark.parametrize("solver", ["dense", "pcg"])
@pytest.mark.parametrize("layout", ["row", "collection"])
def test_solvers_reach_the_optimum(request, layout, solver):
    scene = request.getfixturevalue(layout)
    problem = scene.problem
    result = bundle_adjust(*problem, linear_solver=solver, pcg_tolerance=1e-6)
    final = _cost(np.asarray(result.cameras), np.asarray(result.points), problem)
    assert final == pytest.approx(float(result.final_cost), rel=1e-9)
    # the true scene is one candidate: the least-squares optimum is at most its cost
    assert final <= _cost(scene.cameras, scene.points, problem) * (1 + 1e-6)
    assert bool(result.converged)
    assert TERMINATIONS[int(result.termination)] in ("function_tolerance", "gradient_tolerance",
                                                     "parameter_tolerance")
    # noise-level optimum: 0.5 sigma^2 (2M - n + 7) for 2M residuals, n unknowns, a 7-dof gauge
    m, n = len(problem.obs), problem.cameras.size + problem.points.size
    assert final == pytest.approx(0.5 * 0.5 ** 2 * (2 * m - n + 7), rel=0.15)
