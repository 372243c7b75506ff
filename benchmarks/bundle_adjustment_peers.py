"""The bundle-adjustment peers, for the benchmarks: Ceres (through pycolmap) and SciPy.

Ceres runs through pycolmap's own Ceres bundle adjuster (``pycolmap`` 4.2.1 + ``pyceres`` 2.6,
the ``bench`` extra; both wheels carry Ceres 2.2): the BAL problem becomes a pycolmap
Reconstruction with one RADIAL camera per image (f, cx = cy = 0 held, k1, k2), the pose
``R' = diag(1, -1, -1) R``, ``t' = diag(1, -1, -1) t`` and observations ``(x, -y)``, which is
exactly BAL's model (``bal.projection``); pycolmap builds the Ceres problem (quaternion
manifolds, principal point held) and we solve it with our own solver options. COLMAP's cost
is zero for a point behind its camera, so compare on problems without such points
(``front_subset``) and score every result with the same BAL residual (``bal_cost``).

SciPy runs ``least_squares(method="trf", jac_sparsity=..., x_scale="jac")`` as its
bundle-adjustment cookbook does.
"""
from __future__ import annotations

import resource
import time

import jax
import numpy as np

from jvtrack.calibration.bal import BALProblem, bal_residuals, observe

FLIP = np.array([1.0, -1.0, -1.0])


def _observe(cameras, points, problem):
    """``bal.observe`` of the problem's observations in float64, as numpy arrays."""
    with jax.enable_x64(True):
        terms = observe(np.asarray(cameras, np.float64), np.asarray(points, np.float64),
                        problem.cam_idx, problem.pt_idx)
        return jax.tree_util.tree_map(np.asarray, terms)


def bal_cost(cameras, points, problem):
    """``0.5 * sum(residuals ** 2)`` of BAL cameras and points on the problem's observations."""
    residual = _observe(cameras, points, problem).pixels - problem.obs
    return 0.5 * float(np.sum(residual ** 2))


def front_subset(problem):
    """The problem without the points that are behind (P_z >= 0, BAL looks down -z) any camera
    observing them at the start. Returns (BALProblem re-indexed, number of points dropped)."""
    behind = _observe(problem.cameras, problem.points, problem).p_cam[:, 2] >= 0.0
    bad = np.zeros(len(problem.points), bool)
    bad[problem.pt_idx[behind]] = True
    keep_obs = ~bad[problem.pt_idx]
    new_index = np.cumsum(~bad) - 1
    return BALProblem(problem.cameras.copy(), problem.points[~bad].copy(),
                      problem.cam_idx[keep_obs], new_index[problem.pt_idx[keep_obs]].astype(
                          np.int32), problem.obs[keep_obs]), int(bad.sum())


def rss_mb():
    """Resident memory of this process now, MiB."""
    import psutil

    return psutil.Process().memory_info().rss / 2 ** 20


def peak_rss_mb():
    """Peak resident memory of this process so far, MiB (Linux ru_maxrss is in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _reconstruction(problem):
    import pycolmap
    from scipy.spatial.transform import Rotation

    rec = pycolmap.Reconstruction()
    size = int(2 * np.abs(problem.obs).max()) + 2
    order = np.argsort(problem.cam_idx, kind="stable")
    cam_starts = np.searchsorted(problem.cam_idx[order], np.arange(len(problem.cameras) + 1))
    local = np.empty(len(problem.obs), np.int64)  # index of each observation in its image
    for i, cam in enumerate(problem.cameras):
        sel = order[cam_starts[i]:cam_starts[i + 1]]
        local[sel] = np.arange(len(sel))
        camera = pycolmap.Camera(camera_id=i + 1, model="RADIAL", width=size, height=size,
                                 params=[cam[6], 0.0, 0.0, cam[7], cam[8]])
        rec.add_camera_with_trivial_rig(camera)
        points2d = pycolmap.Point2DList(
            [pycolmap.Point2D(np.array([problem.obs[m, 0], -problem.obs[m, 1]])) for m in sel])
        image = pycolmap.Image(image_id=i + 1, camera_id=i + 1, name=str(i), points2D=points2d)
        rotation = FLIP[:, None] * Rotation.from_rotvec(cam[:3]).as_matrix()
        pose = pycolmap.Rigid3d(pycolmap.Rotation3d(Rotation.from_matrix(rotation).as_quat()),
                                FLIP * cam[3:6])
        rec.add_image_with_trivial_frame(image, pose)
    by_point = np.argsort(problem.pt_idx, kind="stable")
    starts = np.searchsorted(problem.pt_idx[by_point], np.arange(len(problem.points) + 1))
    ids = []
    for j, xyz in enumerate(problem.points):
        track = pycolmap.Track()
        for m in by_point[starts[j]:starts[j + 1]]:
            track.add_element(int(problem.cam_idx[m]) + 1, int(local[m]))
        ids.append(rec.add_point3D(xyz, track))
    return rec, ids


def _bal_from_reconstruction(rec, ids, num_cameras):
    from scipy.spatial.transform import Rotation

    cameras = np.empty((num_cameras, 9))
    for i in range(num_cameras):
        pose = rec.image(i + 1).cam_from_world()
        rotation = FLIP[:, None] * pose.rotation.matrix()
        params = rec.camera(i + 1).params
        cameras[i, :3] = Rotation.from_matrix(rotation).as_rotvec()
        cameras[i, 3:6] = FLIP * np.asarray(pose.translation)
        cameras[i, 6:] = params[0], params[3], params[4]
    points = np.array([rec.point3D(k).xyz for k in ids])
    return cameras, points


def solve_ceres(problem, *, linear_solver="SPARSE_SCHUR", threads=1, max_iterations=50,
                function_tolerance=1e-6):
    """Ceres LM on a BAL problem. Returns a dict: cameras (C, 9), points (P, 3) (BAL form),
    seconds (wall clock of ``pyceres.solve``), cpu_seconds, iterations, ceres_cost (Ceres'
    own final cost), termination."""
    import pyceres
    import pycolmap

    rec, ids = _reconstruction(problem)
    options = pycolmap.BundleAdjustmentOptions()
    options.refine_principal_point = False
    options.min_track_length = 1
    options.ceres.loss_function_type = pycolmap.LossFunctionType.TRIVIAL
    config = pycolmap.BundleAdjustmentConfig()
    for i in range(len(problem.cameras)):
        config.add_image(i + 1)
    adjuster = pycolmap.create_default_ceres_bundle_adjuster(options, config, rec)
    solver = pyceres.SolverOptions()
    solver.linear_solver_type = getattr(pyceres.LinearSolverType, linear_solver)
    if linear_solver == "ITERATIVE_SCHUR":
        solver.preconditioner_type = pyceres.PreconditionerType.SCHUR_JACOBI
    solver.num_threads = threads
    solver.max_num_iterations = max_iterations
    solver.function_tolerance = function_tolerance
    summary = pyceres.SolverSummary()
    wall, cpu = time.perf_counter(), time.process_time()
    pyceres.solve(solver, adjuster.problem, summary)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    cameras, points = _bal_from_reconstruction(rec, ids, len(problem.cameras))
    return dict(cameras=cameras, points=points, seconds=wall, cpu_seconds=cpu,
                iterations=summary.num_successful_steps + summary.num_unsuccessful_steps,
                ceres_cost=summary.final_cost, termination=str(summary.termination_type))


def jacobian_sparsity(num_cameras, num_points, cam_idx, pt_idx):
    """(2M, 9C + 3P) 0/1 pattern: each residual row depends on its camera and its point."""
    import scipy.sparse

    m = len(cam_idx)
    rows = np.repeat(np.arange(2 * m), 12)
    cam_cols = cam_idx[:, None] * 9 + np.arange(9)
    pt_cols = 9 * num_cameras + pt_idx[:, None] * 3 + np.arange(3)
    cols = np.repeat(np.hstack([cam_cols, pt_cols]), 2, axis=0).ravel()
    shape = (2 * m, 9 * num_cameras + 3 * num_points)
    return scipy.sparse.csr_matrix((np.ones(rows.size, np.int8), (rows, cols)), shape=shape)


def solve_scipy(problem, *, ftol=1e-6):
    """SciPy ``least_squares`` (trf, sparse Jacobian pattern, x_scale="jac"). Returns a dict:
    cameras, points, seconds, cpu_seconds, iterations (function evaluations)."""
    from scipy.optimize import least_squares

    c = len(problem.cameras)
    residuals = jax.jit(bal_residuals)  # bal's model, compiled once, called in float64

    def fun(x):
        with jax.enable_x64(True):
            return np.asarray(residuals(x[:9 * c].reshape(c, 9), x[9 * c:].reshape(-1, 3),
                                        problem.cam_idx, problem.pt_idx, problem.obs)).ravel()

    x0 = np.hstack([problem.cameras.ravel(), problem.points.ravel()])
    sparsity = jacobian_sparsity(c, len(problem.points), problem.cam_idx, problem.pt_idx)
    wall, cpu = time.perf_counter(), time.process_time()
    out = least_squares(fun, x0, jac_sparsity=sparsity, x_scale="jac", ftol=ftol, method="trf")
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return dict(cameras=out.x[:9 * c].reshape(c, 9), points=out.x[9 * c:].reshape(-1, 3),
                seconds=wall, cpu_seconds=cpu, iterations=int(out.nfev))
