"""Bundle adjustment on BAL ladybug_49_7776: jvtrack against SciPy's sparse least_squares.

Both run in this one process on the same problem. SciPy is set up as its bundle-adjustment
cookbook does: ``least_squares(method="trf", jac_sparsity=<camera/point pattern>,
x_scale="jac", ftol=1e-4)`` on a vectorized numpy residual. jvtrack runs ``bundle_adjust`` with its
defaults; its compile time is reported apart from its solve time. The jvtrack result is also
re-scored with the numpy residual, so both costs come from the same function.

Targets (issue 3): jvtrack final cost <= 1.01 * 1.3409e4 and jvtrack solve >= 3x faster than SciPy.

    JAX_PLATFORMS=cpu python benchmarks/bundle_adjustment_vs_scipy.py [--maxiter 20]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import scipy.sparse
from scipy.optimize import least_squares

from jvtrack.calibration.bal import load_bal
from jvtrack.calibration.bundle import timed_bundle_adjust

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
PROBLEM = DATA / "bal" / "ladybug_49_7776" / "problem-49-7776-pre.txt"
REFERENCE_COST = 1.3409e4  # SciPy least_squares on this problem (DESIGN.md section 5)


def numpy_residuals(cameras, points, cam_idx, pt_idx, obs):
    """(M, 2) BAL residuals in numpy (Rodrigues formula, one row per observation)."""
    cams, pts = cameras[cam_idx], points[pt_idx]
    rvec = cams[:, :3]
    theta = np.linalg.norm(rvec, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        axis = np.where(theta > 0, rvec / theta, 0.0)
    cos, sin = np.cos(theta), np.sin(theta)
    dot = np.sum(pts * axis, axis=1, keepdims=True)
    p_cam = cos * pts + sin * np.cross(axis, pts) + (1 - cos) * dot * axis + cams[:, 3:6]
    p = -p_cam[:, :2] / p_cam[:, 2:3]
    r2 = np.sum(p * p, axis=1, keepdims=True)
    return cams[:, 6:7] * (1 + cams[:, 7:8] * r2 + cams[:, 8:9] * r2 ** 2) * p - obs


def jacobian_sparsity(num_cameras, num_points, cam_idx, pt_idx):
    """(2M, 9C + 3P) 0/1 pattern: each residual row depends on its camera and its point."""
    m = len(cam_idx)
    rows = np.repeat(np.arange(2 * m), 12)
    cam_cols = cam_idx[:, None] * 9 + np.arange(9)
    pt_cols = 9 * num_cameras + pt_idx[:, None] * 3 + np.arange(3)
    cols = np.repeat(np.hstack([cam_cols, pt_cols]), 2, axis=0).ravel()
    shape = (2 * m, 9 * num_cameras + 3 * num_points)
    return scipy.sparse.csr_matrix((np.ones(rows.size, np.int8), (rows, cols)), shape=shape)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", default=str(PROBLEM), help="BAL file (default: ladybug)")
    parser.add_argument("--maxiter", type=int, default=20, help="jvtrack LM iteration cap")
    args = parser.parse_args()
    prob = load_bal(args.problem)
    num_cameras, num_points = len(prob.cameras), len(prob.points)
    print(f"{args.problem}: {num_cameras} cameras, {num_points} points, "
          f"{len(prob.obs)} observations")

    result, compile_s, jv_solve_s = timed_bundle_adjust(*prob, maxiter=args.maxiter)
    jv_cost = float(result.final_cost)
    jv_rescored = 0.5 * np.sum(numpy_residuals(
        np.asarray(result.cameras), np.asarray(result.points), prob.cam_idx, prob.pt_idx,
        prob.obs) ** 2)

    def fun(x):
        split = 9 * num_cameras
        return numpy_residuals(x[:split].reshape(-1, 9), x[split:].reshape(-1, 3),
                               prob.cam_idx, prob.pt_idx, prob.obs).ravel()

    x0 = np.hstack([prob.cameras.ravel(), prob.points.ravel()])
    sparsity = jacobian_sparsity(num_cameras, num_points, prob.cam_idx, prob.pt_idx)
    start = time.perf_counter()
    sp = least_squares(fun, x0, jac_sparsity=sparsity, x_scale="jac", ftol=1e-4, method="trf")
    sp_solve_s = time.perf_counter() - start

    print(f"initial cost            {float(result.initial_cost):.6e} "
          f"(numpy: {0.5 * np.sum(fun(x0) ** 2):.6e})")
    print(f"jvtrack final cost      {jv_cost:.6e} (numpy re-score {jv_rescored:.6e}), "
          f"{int(result.iterations)} LM iterations, "
          f"ratio to reference {jv_cost / REFERENCE_COST:.4f}")
    print(f"scipy   final cost      {sp.cost:.6e}, {sp.nfev} evaluations, "
          f"ratio to reference {sp.cost / REFERENCE_COST:.4f}")
    print(f"jvtrack compile         {compile_s:.2f} s (not in the solve time)")
    print(f"jvtrack solve           {jv_solve_s:.2f} s")
    print(f"scipy   solve           {sp_solve_s:.2f} s")
    print(f"speed-up (scipy / jvtrack solve) {sp_solve_s / jv_solve_s:.1f}x")
    cost_ok = jv_cost <= 1.01 * REFERENCE_COST
    speed_ok = sp_solve_s >= 3 * jv_solve_s
    print(f"targets: cost <= 1.01 x reference: {'met' if cost_ok else 'MISSED'}; "
          f">= 3x faster than scipy: {'met' if speed_ok else 'MISSED'}")


if __name__ == "__main__":
    main()
