"""Bundle adjustment on BAL ladybug-49-7776: jvtrack against Ceres and SciPy, in one run.

    JAX_PLATFORMS=cpu python benchmarks/bundle_adjustment_vs_ceres.py [--problem F] [--no-scipy]
        [--dense] [--full] [--collection trafalgar-21|trafalgar-93]

Like with like: COLMAP's cost (Ceres' peer here, ``bundle_adjustment_peers.py``) is zero for a
point behind its camera, so every solver runs on the problem without the points behind a camera
that observes them (ladybug: 10 points, 31 observations) and every final cost is the same numpy
BAL residual of the returned cameras and points. ``--full`` also runs jvtrack on the full
problem (its own cost). Times are wall clock (and CPU time: this machine is shared) of the solve
alone; jvtrack's compile is reported apart, and once more with XLA's default emitters. Ceres
runs LM with SPARSE_SCHUR and with ITERATIVE_SCHUR + SCHUR_JACOBI, one thread, function
tolerance 1e-6 (as jvtrack's default); SciPy ``least_squares`` with ftol 1e-6.

``--collection`` solves, instead of a BAL file, a synthetic photo collection of the shape of
BAL's Trafalgar-21 or Trafalgar-93 (cameras, points, mean track length;
``bal_synthetic.synthetic_collection``, seed 0), and prints the true scene's cost too.

Targets (issue 14): ladybug, jvtrack solve <= 2x Ceres SPARSE_SCHUR, final cost within 0.5% of
Ceres', compile <= 5 s; problems of up to 100 cameras and 300,000 observations, within 3x Ceres
and faster than SciPy.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import numpy as np
from bundle_adjustment_peers import bal_cost, front_subset, solve_ceres, solve_scipy

from jvtrack.calibration import bal_synthetic, compiler_options
from jvtrack.calibration.bal import load_bal
from jvtrack.calibration.bundle import TERMINATIONS, bundle_adjust, timed_bundle_adjust

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
PROBLEM = DATA / "bal" / "ladybug_49_7776" / "problem-49-7776-pre.txt"
XLA_DEFAULT = {"xla_cpu_use_fusion_emitters": True}  # undoes compiler_options.FAST_COMPILE
# BAL's Trafalgar problems: cameras, points, mean observations per point
COLLECTIONS = {"trafalgar-21": (21, 11315, 36455 / 11315),
               "trafalgar-93": (93, 61203, 287451 / 61203)}


def run_jvtrack(problem, **options):
    """jvtrack's solve, a dict like the peers': compiled ahead of time (compile_seconds), then
    the compiled solve timed (seconds, cpu_seconds) on a second call, so that the CPU time is
    the solve's alone."""
    result, compile_s, _ = timed_bundle_adjust(*problem, **options)
    wall, cpu = time.perf_counter(), time.process_time()
    result = jax.block_until_ready(bundle_adjust(*problem, **options))
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return dict(cameras=np.asarray(result.cameras), points=np.asarray(result.points),
                seconds=wall, compile_seconds=compile_s, cpu_seconds=cpu,
                iterations=int(result.iterations), own_cost=float(result.final_cost),
                termination=TERMINATIONS[int(result.termination)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", default=str(PROBLEM), help="BAL file (default: ladybug)")
    parser.add_argument("--no-scipy", action="store_true", help="skip SciPy (minutes)")
    parser.add_argument("--dense", action="store_true",
                        help="also jvtrack with linear_solver='dense' (exact Schur + Cholesky)")
    parser.add_argument("--full", action="store_true",
                        help="also jvtrack on the full problem (behind-camera points kept)")
    parser.add_argument("--collection", choices=sorted(COLLECTIONS),
                        help="instead of --problem, a synthetic photo collection of this shape")
    args = parser.parse_args()
    if args.collection:
        num_cameras, num_points, track = COLLECTIONS[args.collection]
        scene = bal_synthetic.synthetic_collection(num_cameras, num_points, mean_track=track)
        full, name = scene.problem, f"synthetic {args.collection}"
    else:
        full, name = load_bal(args.problem), args.problem
    problem, dropped = front_subset(full)
    print(f"{name}: {len(full.cameras)} cameras, {len(full.points)} points, "
          f"{len(full.obs)} observations; like-with-like problem without {dropped} points "
          f"behind a camera: {len(problem.points)} points, {len(problem.obs)} observations")
    print(f"initial BAL cost {bal_cost(problem.cameras, problem.points, problem):.6e}")
    if args.collection:
        print(f"true scene's BAL cost {bal_cost(scene.cameras, scene.points, problem):.6e}")
    print(f"\n{'solver':24s} {'steps':>5s} {'final BAL cost':>15s} {'/ceres':>8s} "
          f"{'solve s':>8s} {'cpu s':>7s} {'solve/ceres':>11s} {'compile s':>9s}", flush=True)

    solvers = [("ceres SPARSE_SCHUR", lambda: solve_ceres(problem, linear_solver="SPARSE_SCHUR")),
               ("jvtrack", lambda: run_jvtrack(problem)),
               ("ceres ITERATIVE_SCHUR",
                lambda: solve_ceres(problem, linear_solver="ITERATIVE_SCHUR"))]
    if args.dense:
        solvers.append(("jvtrack dense", lambda: run_jvtrack(problem, linear_solver="dense")))
    if not args.no_scipy:
        solvers.append(("scipy least_squares", lambda: solve_scipy(problem)))
    runs = {}
    for name, solve in solvers:  # each row printed when done: a time limit keeps the rest
        run = runs[name] = solve()
        ceres = runs["ceres SPARSE_SCHUR"]
        cost = bal_cost(run["cameras"], run["points"], problem)
        ceres_cost = bal_cost(ceres["cameras"], ceres["points"], problem)
        compile_s = run.get("compile_seconds")
        print(f"{name:24s} {run['iterations']:5d} {cost:15.6e} {cost / ceres_cost:8.5f} "
              f"{run['seconds']:8.2f} {run['cpu_seconds']:7.2f} "
              f"{run['seconds'] / ceres['seconds']:11.2f} "
              f"{'' if compile_s is None else f'{compile_s:9.2f}'}", flush=True)
    jv, ceres = runs["jvtrack"], runs["ceres SPARSE_SCHUR"]
    if "scipy least_squares" in runs:
        print(f"speed-up over scipy: {runs['scipy least_squares']['seconds'] / jv['seconds']:.1f}x")
    time_ratio = jv["seconds"] / ceres["seconds"]
    if args.collection:
        scipy = runs.get("scipy least_squares", {}).get("seconds", float("nan"))
        print(f"targets: solve <= 3x ceres SPARSE_SCHUR: {time_ratio:.2f}x "
              f"{'met' if time_ratio <= 3 else 'MISSED'}; faster than scipy: "
              f"{jv['seconds'] / scipy:.3f}x of its time", flush=True)
        return
    cost_ratio = (bal_cost(jv["cameras"], jv["points"], problem)
                  / bal_cost(ceres["cameras"], ceres["points"], problem))
    print(f"targets: solve <= 2x ceres SPARSE_SCHUR: {time_ratio:.2f}x "
          f"{'met' if time_ratio <= 2 else 'MISSED'}; cost within 0.5% of ceres: "
          f"{cost_ratio:.5f} {'met' if abs(cost_ratio - 1) <= 5e-3 else 'MISSED'}; "
          f"compile <= 5 s: {jv['compile_seconds']:.2f} s "
          f"{'met' if jv['compile_seconds'] <= 5 else 'MISSED'}", flush=True)
    _, default_s, _ = timed_bundle_adjust(*problem, xla_options=XLA_DEFAULT)
    print(f"jvtrack's compile with XLA's default emitters instead of "
          f"{compiler_options.options()}: {default_s:.2f} s "
          f"({default_s / jv['compile_seconds']:.2f}x)", flush=True)
    if args.full:
        whole = run_jvtrack(full)
        print(f"jvtrack on the full problem: {whole['iterations']} steps, final cost "
              f"{whole['own_cost']:.6e} ({whole['termination']}), solve "
              f"{whole['seconds']:.2f} s, compile {whole['compile_seconds']:.2f} s")


if __name__ == "__main__":
    main()
