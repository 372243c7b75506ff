"""Gradients through bundle_adjust by implicit differentiation, checked against finite
differences in float64 on a small synthetic problem (no shared data)."""
import jax
import numpy as np
from jax.test_util import check_grads

from jvtrack.calibration import bal_synthetic
from jvtrack.calibration.bundle import bundle_adjust


def test_gradients_through_the_solve():
    """d(points, free camera) / d(obs) by implicit differentiation equals finite differences.
    Cameras 0..4 are held (they fix the gauge); camera 5 and the points are free."""
    scene = bal_synthetic.synthetic_bal(6, 30, noise_px=0.5, outlier_fraction=0.0, seed=2)
    problem = scene.problem
    assert np.sum(problem.cam_idx == 5) >= 6  # the free camera is well observed
    fixed = np.arange(6) < 5
    weights = np.random.default_rng(0).normal(size=(30, 3))

    def solve(obs):
        result = bundle_adjust(problem.cameras, problem.points, problem.cam_idx, problem.pt_idx,
                               obs, fixed_cameras=fixed, function_tolerance=1e-15,
                               gradient_tolerance=1e-12, parameter_tolerance=1e-15,
                               maxiter=100)
        return (jax.numpy.sum(result.points * weights) + jax.numpy.sum(result.cameras[5, :6])
                + 1e-3 * result.final_cost)

    with jax.enable_x64(True):
        obs = jax.numpy.asarray(problem.obs)
        # finite differences through the solve carry its localization floor: the float64
        # rounding of ~300 px projections hides cost changes below ~1e-13, which leaves x* to
        # about 1e-9 (measured: 2e-4 relative noise in the difference at eps 1e-3, 5e-4 at 1e-5)
        check_grads(solve, (obs,), order=1, modes=["rev"], eps=1e-3, atol=1e-6, rtol=1e-3)
        assert np.any(np.abs(jax.grad(solve)(obs)) > 1e-3)
