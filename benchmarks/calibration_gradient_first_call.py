"""The first ``jax.grad`` through mono and stereo calibration: implicit differentiation of the
views' own cost gradient (``least_squares.view_gradient``, what mono and stereo calibration
pass) beside jaxopt's own implicit differentiation (``solve``'s default: its ``J^T r`` by
reverse mode through the block JVP of ``least_squares.view_blocks``), each in a fresh process.

    python benchmarks/calibration_gradient_first_call.py [--repeats 2]

A fresh process detects the corners of the shared stereo set, runs the calibration once (so the
forward solve is compiled), then times ``jax.jit(jax.value_and_grad(f))`` on the corners: its
trace and lowering, its compile, and its first run. ``f`` is mono's ``fx`` of the left camera,
or stereo's baseline ``|T|`` refined from the calibration's optimum (notebook 03's two
gradients). The two ways run one after the other, ``--repeats`` times alternating; the script
prints each time, the ratio of the medians, and the largest gradient difference.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

CHILD = r"""
import glob, json, sys, time
import jax, jax.numpy as jnp, numpy as np
jax.config.update("jax_enable_x64", True)
from jvtrack import shared_data
from jvtrack.calibration import chessboard, mono, stereo_calibration as sc
problem, way = sys.argv[1:3]
data = shared_data.path("calibration", "opencv_stereo_9x6")
board = chessboard.Board(9, 6, 1.0)
detect = [chessboard.detect(sorted(glob.glob(str(data / f"{side}*.jpg"))), board)
          for side in ("left", "right")]
obj = jnp.asarray(board.object_points())
cl, cr = (jnp.asarray(d.corners) for d in detect)
size = jnp.asarray(detect[0].image_size, jnp.float64)
if problem == "mono":
    mono.calibrate(obj, cl, size)
    fn = mono._view_gradient if way == "views" else None
    def f(c):  # the focal length fx of mono.calibrate's solve, with the chosen gradient_fn
        x0 = mono.pack(*mono.initial_estimate(obj, c, size)[:3])
        return mono.least_squares.solve(mono.residuals, x0, obj, c, gradient_fn=fn).params[0]
    inputs = (cl,)
else:
    pair = sc.calibrate(obj, cl, cr, size)
    x0 = sc.pack(pair.intrinsics_left, pair.intrinsics_right, pair.rvec, pair.T, pair.rvecs,
                 pair.tvecs)
    fn = sc._view_gradient if way == "views" else None
    def f(c_left, c_right):
        x = sc.least_squares.solve(sc.residuals, x0, obj, c_left, c_right, gradient_fn=fn).params
        return jnp.linalg.norm(sc.unpack(x)[3])
    inputs = (cl, cr)
grad = jax.jit(jax.value_and_grad(f, argnums=tuple(range(len(inputs)))))
start = time.perf_counter()
lowered = grad.lower(*inputs)
traced = time.perf_counter()
compiled = lowered.compile()
done = time.perf_counter()
value, grads = jax.block_until_ready(compiled(*inputs))
ran = time.perf_counter()
print(json.dumps({"trace_s": traced - start, "compile_s": done - traced, "run_s": ran - done,
                  "value": float(value),
                  "grad": np.concatenate([np.ravel(g) for g in grads]).tolist()}))
"""

WAYS = ("views", "jaxopt")


def first_call(problem: str, way: str) -> dict:
    done = subprocess.run([sys.executable, "-c", CHILD, problem, way], check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--problems", nargs="+", default=["mono", "stereo"],
                        choices=["mono", "stereo"])
    args = parser.parse_args(argv)
    print("first jax.grad through calibration on the shared stereo set (fresh process each; "
          "seconds)")
    for problem in args.problems:
        runs = {way: [] for way in WAYS}
        for _ in range(args.repeats):
            for way in WAYS:
                runs[way].append(first_call(problem, way))
        for way in WAYS:
            print(f"{problem:6s} {way:9s} " + ", ".join(
                f"{key[:-2]} {' / '.join(f'{r[key]:.2f}' for r in runs[way])}"
                for key in ("trace_s", "compile_s", "run_s")))
        total = {way: statistics.median(r["trace_s"] + r["compile_s"] + r["run_s"]
                                        for r in runs[way]) for way in WAYS}
        gap = max(abs(a - b) for a, b in zip(runs["views"][0]["grad"],
                                             runs["jaxopt"][0]["grad"]))
        print(f"{problem:6s} first call (trace + compile + run) jaxopt / views: "
              f"{total['jaxopt'] / total['views']:.2f}x; largest gradient difference "
              f"{gap:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
