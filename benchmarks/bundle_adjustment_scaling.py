"""Bundle adjustment scaling: synthetic BAL problems at 1x, 10x, 100x ladybug's size, jvtrack
against Ceres, in one run; solve time and peak memory against the number of observations.

    JAX_PLATFORMS=cpu python benchmarks/bundle_adjustment_scaling.py [--scales 1,10,100]
        [--maxiter 50] [--plot bundle_adjustment_scaling.png] [--skip "100:ceres ITERATIVE_SCHUR"]

Problems: ``jvtrack.calibration.bal_synthetic.synthetic_bal(49 s, 7776 s)`` (a row of BAL
cameras over a random scene, tracks of 2 to 6 cameras, about 4 s x 7,776 observations),
0.5 px noise, 0.1% outliers of up to 30 px, perturbed initial values; the same seed for both
solvers. Each solve runs in its own child process (this script with ``--child``), so that its
peak resident memory (ru_maxrss, minus the resident size just before the solve; for jvtrack
after the compile, whose own peak can still dominate at small sizes, so jvtrack's XLA buffer
total, arguments + outputs + temporaries from ``memory_analysis``, is printed too) is its own.
jvtrack runs ``bundle_adjust`` with its defaults (``linear_solver="auto"``: PCG at these
sizes), Ceres LM with ITERATIVE_SCHUR + SCHUR_JACOBI and with SPARSE_SCHUR, one thread; both
with function tolerance 1e-6 and the same iteration cap. Costs: the numpy BAL cost of each
result. Ratios are against the Ceres runs of this same process tree.

Targets (issue 14): 100x within 3x Ceres, memory linear in the observations.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np
from bundle_adjustment_peers import bal_cost, peak_rss_mb, rss_mb, solve_ceres

from jvtrack.calibration import bal_synthetic

SOLVERS = ("jvtrack", "ceres ITERATIVE_SCHUR", "ceres SPARSE_SCHUR")


def _problem(scale, seed):
    return bal_synthetic.synthetic_bal(bal_synthetic.LADYBUG_CAMERAS * scale,
                                       bal_synthetic.LADYBUG_POINTS * scale, seed=seed)


def child(solver, scale, seed, maxiter):
    """Solve one problem in this process; print one JSON line."""
    scene = _problem(scale, seed)
    problem = scene.problem
    before = rss_mb()  # jvtrack: reset after its compile
    if solver == "jvtrack":
        import jax

        from jvtrack.calibration import bundle

        options = dict(loss="linear", f_scale=1.0, fixed_cameras=None, fixed_points=None,
                       maxiter=maxiter, function_tolerance=1e-6, gradient_tolerance=1e-10,
                       parameter_tolerance=1e-8, linear_solver="auto", pcg_maxiter=50,
                       pcg_tolerance=0.0, pcg_eta=0.1)  # bundle_adjust's defaults, maxiter as given
        with jax.enable_x64(True):
            args, static = bundle._arguments(*problem, **options)
            start = time.perf_counter()
            compiled = bundle._bundle_adjust.lower(*args, **static).compile()
            compile_s = time.perf_counter() - start
            memory = compiled.memory_analysis()
            before = rss_mb()
            wall, cpu = time.perf_counter(), time.process_time()
            result = jax.block_until_ready(compiled(*args))
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        out = dict(seconds=wall, compile_seconds=compile_s, cpu_seconds=cpu,
                   iterations=int(result.iterations),
                   termination=bundle.TERMINATIONS[int(result.termination)],
                   linear_solver=static["linear_solver"],
                   xla_mb=(memory.argument_size_in_bytes + memory.output_size_in_bytes
                           + memory.temp_size_in_bytes) / 2 ** 20)
        cameras, points = np.asarray(result.cameras), np.asarray(result.points)
    else:
        run = solve_ceres(problem, linear_solver=solver.split()[1], max_iterations=maxiter)
        out = {k: run[k] for k in ("seconds", "cpu_seconds", "iterations", "termination")}
        cameras, points = run["cameras"], run["points"]
    out.update(solver=solver, scale=scale, observations=len(problem.obs),
               cameras=len(problem.cameras), points=len(problem.points),
               cost=bal_cost(cameras, points, problem),
               truth_cost=bal_cost(scene.cameras, scene.points, problem),
               initial_cost=bal_cost(problem.cameras, problem.points, problem),
               peak_mb=peak_rss_mb(), solve_mb=peak_rss_mb() - before)
    print(json.dumps(out))


def plot(rows, path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(10, 4))
    canvas = FigureCanvasAgg(figure)
    for k, (key, label) in enumerate((("seconds", "solve time, s"),
                                      ("solve_mb", "peak memory of the solve, MiB"))):
        axes = figure.add_subplot(1, 2, k + 1)
        for solver in SOLVERS:
            mine = sorted((r for r in rows if r["solver"] == solver),
                          key=lambda r: r["observations"])
            axes.loglog([r["observations"] for r in mine], [max(r[key], 1e-3) for r in mine],
                        "o-", label=solver)
            if key == "solve_mb" and solver == "jvtrack":
                axes.loglog([r["observations"] for r in mine], [r["xla_mb"] for r in mine],
                            "o--", label="jvtrack, XLA buffers")
        axes.set_xlabel("observations")
        axes.set_ylabel(label)
        axes.grid(True, which="both", alpha=0.3)
        axes.legend()
    figure.tight_layout()
    canvas.print_png(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scales", default="1,10,100", help="sizes, multiples of ladybug's")
    parser.add_argument("--maxiter", type=int, default=50, help="LM step cap, both solvers")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip", default="", metavar="SCALE:SOLVER,...",
                        help='runs to leave out, e.g. "100:ceres ITERATIVE_SCHUR"')
    parser.add_argument("--plot", default="bundle_adjustment_scaling.png", help="PNG to write")
    parser.add_argument("--child", nargs=2, metavar=("SOLVER", "SCALE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], int(args.child[1]), args.seed, args.maxiter)
        return
    rows = []
    print(f"{'scale':>5s} {'obs':>9s} {'solver':22s} {'steps':>5s} {'cost/truth':>10s} "
          f"{'solve s':>8s} {'cpu s':>8s} {'compile s':>9s} {'solve MiB':>9s} {'XLA MiB':>8s} "
          f"{'/ceres IS':>9s} {'/ceres SS':>9s} {'cpu/ceres SS':>12s}", flush=True)
    for scale in (int(s) for s in args.scales.split(",")):
        here = {}
        for solver in SOLVERS:
            if f"{scale}:{solver}" in args.skip.split(","):
                print(f"{scale:5d} {solver}: skipped (--skip)", flush=True)
                continue
            command = [sys.executable, __file__, "--child", solver, str(scale), "--seed",
                       str(args.seed), "--maxiter", str(args.maxiter)]
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode != 0:
                print(f"{scale:5d} {solver}: failed\n{done.stderr[-2000:]}", flush=True)
                continue
            here[solver] = json.loads(done.stdout.strip().splitlines()[-1])
        rows.extend(here.values())
        for solver, r in here.items():
            ratio = {s: (r["seconds"] / here[s]["seconds"] if s in here else float("nan"))
                     for s in SOLVERS[1:]}
            compile_s = f"{r['compile_seconds']:9.2f}" if "compile_seconds" in r else " " * 9
            xla = f"{r['xla_mb']:8.1f}" if "xla_mb" in r else " " * 8
            cpu_ratio = (r["cpu_seconds"] / here[SOLVERS[2]]["cpu_seconds"]
                         if SOLVERS[2] in here else float("nan"))
            print(f"{scale:5d} {r['observations']:9d} {solver:22s} {r['iterations']:5d} "
                  f"{r['cost'] / r['truth_cost']:10.5f} {r['seconds']:8.2f} "
                  f"{r['cpu_seconds']:8.2f} {compile_s} {r['solve_mb']:9.1f} {xla} "
                  f"{ratio[SOLVERS[1]]:9.2f} {ratio[SOLVERS[2]]:9.2f} {cpu_ratio:12.2f}",
                  flush=True)
    plot(rows, args.plot)
    print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
