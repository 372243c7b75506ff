"""``jvtrack ba PROBLEM.txt --out F.json``: bundle adjustment of a BAL problem file.

Writes ``{"initial_cost", "final_cost", "iterations", "converged", "compile_seconds",
"solve_seconds"}`` (a contract: these names are relied on). ``converged`` is whether LM stopped
on one of its tolerances (relative cost change, gradient or step, as Ceres) rather than at the
``--maxiter`` cap, with finite costs (:attr:`jvtrack.calibration.bundle.BundleResult.converged`);
the reason is printed. Compiled solves are kept in jax's persistent compilation cache
(:func:`jvtrack.calibration.compilation_cache.enable_compilation_cache`), so a second run on a
problem of the same sizes skips the compile. Costs are
``0.5 * sum(residuals ** 2)`` in pixels^2 (the robust cost with ``--loss``); seconds are
wall-clock, the compile apart from the solve. The problem file may be compressed (``.bz2``,
``.gz``, as BAL problems are distributed). The command warns on stderr when the solve stopped at
the iteration cap and when the problem is under-determined (no more residuals than parameters
beyond the 7 of the gauge, or points seen from one camera only: the cost can then fall to 0
without fixing the cameras or points).
"""
from __future__ import annotations

import json
import sys

import numpy as np

from jvtrack.calibration.bal import CAMERA_SIZE, POINT_SIZE
from jvtrack.calibration.bundle import LOSSES
from jvtrack.cli import outputs, progress

GAUGE = 7  # a similarity transform of the whole scene leaves the BAL cost unchanged


def register(subparsers) -> None:
    """Add the ``ba`` command to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "ba", help="bundle adjustment of a BAL problem",
        description="Bundle adjustment of a Bundle Adjustment in the Large (BAL) text file "
                    "(camera = Rodrigues(3), t(3), f, k1, k2) by Levenberg-Marquardt; writes the "
                    "initial and final cost, the iteration count and the compile and solve times.")
    p.add_argument("problem", help="BAL problem file (text, or compressed .bz2 / .gz)")
    p.add_argument("--out", required=True, help="JSON file to write")
    p.add_argument("--loss", choices=LOSSES, default="linear", help="robust loss (default: linear)")
    p.add_argument("--f-scale", type=float, default=1.0,
                   help="inlier scale of the robust loss in pixels (default: 1.0)")
    p.add_argument("--maxiter", type=int, default=50,
                   help="LM step cap, accepted and rejected steps (default: 50, as Ceres)")
    p.set_defaults(func=run_ba)


def run_ba(args) -> int:
    """Run the ``ba`` command from parsed arguments; returns the exit status (0)."""
    from jvtrack.calibration.bal import load_bal
    from jvtrack.calibration.bundle import TERMINATIONS, timed_bundle_adjust
    from jvtrack.calibration.compilation_cache import enable_compilation_cache

    if args.maxiter < 1:
        raise ValueError(f"--maxiter must be at least 1, got {args.maxiter}")
    out = outputs.check_file(args.out)
    enable_compilation_cache()
    with progress.ticking(f"reading {args.problem}"):
        problem = load_bal(args.problem)
    print(f"{args.problem}: {len(problem.cameras)} cameras, {len(problem.points)} points, "
          f"{len(problem.obs)} observations", flush=True)
    _warn_underdetermined(problem)

    with progress.ticking("bundle adjustment") as stage:
        def log(message):
            print(message, flush=True)
            stage(message.rstrip("."))

        result, compile_seconds, solve_seconds = timed_bundle_adjust(
            *problem, loss=args.loss, f_scale=args.f_scale, maxiter=args.maxiter, log=log)
    summary = {
        "initial_cost": float(result.initial_cost),
        "final_cost": float(result.final_cost),
        "iterations": int(result.iterations),
        "converged": bool(result.converged),
        "compile_seconds": compile_seconds,
        "solve_seconds": solve_seconds,
    }
    print(f"cost {summary['initial_cost']:.6g} -> {summary['final_cost']:.6g} after "
          f"{summary['iterations']} iterations (compile {compile_seconds:.1f} s, "
          f"solve {solve_seconds:.1f} s); stopped on {TERMINATIONS[int(result.termination)]}")
    if not summary["converged"]:
        print(f"jvtrack ba: warning: stopped at the iteration cap (--maxiter {args.maxiter}) "
              "before a tolerance was met; the cost may still fall with a larger --maxiter",
              file=sys.stderr)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


def _warn_underdetermined(problem) -> None:
    """Warn on stderr when the residuals cannot pin down the parameters."""
    n = CAMERA_SIZE * len(problem.cameras) + POINT_SIZE * len(problem.points)
    m = 2 * len(problem.obs)
    if m <= n - GAUGE:
        print(f"jvtrack ba: warning: under-determined problem: {m} residuals for {n} parameters "
              f"({GAUGE} of them a free similarity transform); the cost can reach 0 without "
              "determining the cameras and points", file=sys.stderr)
    views = np.unique(np.stack([problem.pt_idx, problem.cam_idx]), axis=1)[0]
    single = int(np.sum(np.bincount(views, minlength=len(problem.points)) < 2))
    if single:
        print(f"jvtrack ba: warning: {single} of {len(problem.points)} points are seen from "
              "fewer than two cameras, so their depth is not determined", file=sys.stderr)
