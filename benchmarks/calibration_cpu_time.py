"""Calibration's compile and solve in CPU seconds beside cv2's, for a loaded machine.

    JAX_PLATFORMS=cpu python benchmarks/calibration_cpu_time.py [DATA_DIR] [--xla KEY=VALUE ...]

Wall times on a shared machine move with its load; the CPU time of this process
(``time.process_time``: every thread of it) moves much less. For ``mono.calibrate`` (the left
camera) and ``stereo_calibration.calibrate`` on the shared OpenCV 9x6 set (DATA_DIR defaults to
it): the CPU seconds of tracing, lowering and compiling with jvtrack's XLA options (plus any
``--xla`` option, e.g. ``xla_backend_optimization_level=1``), then of a solve (mean of 5), LM
steps and RMS; and the CPU time of ``cv2.calibrateCamera`` (left) and of cv2's mono + mono +
stereo calibration, in the same run. ``calibration_vs_opencv.py`` compares the results.
"""

import sys
import time
from pathlib import Path

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from jvtrack import shared_data
from jvtrack.calibration import chessboard, compiler_options, mono, stereo_calibration

REPEATS = 5


def _cpu(fn, repeats=1):
    """(last result, CPU seconds per call) of ``repeats`` calls of ``fn``."""
    start = time.process_time()
    for _ in range(repeats):
        result = fn()
    return result, (time.process_time() - start) / repeats


def _options(pairs):
    options = dict(compiler_options.options())
    for pair in pairs:
        key, value = pair.split("=")
        options[key] = {"true": True, "false": False}.get(value, value)
        if isinstance(options[key], str) and options[key].lstrip("-").isdigit():
            options[key] = int(options[key])
    return options


def main(data_dir, xla):
    board = chessboard.Board(9, 6, 1.0)
    det = {s: chessboard.detect(sorted(Path(data_dir).glob(f"{s}*.jpg")), board)
           for s in ("left", "right")}
    size, obj = det["left"].image_size, board.object_points()
    o32 = [obj.astype(np.float32)] * len(det["left"].corners)
    c32 = {s: [c.astype(np.float32)[:, None] for c in det[s].corners] for s in det}
    options = _options(xla)
    print(f"{data_dir}: {len(o32)} views; jax {jax.__version__}, cv2 {cv2.__version__}; "
          f"XLA options {options}")
    with jax.enable_x64(True):
        jobj, jsize = jnp.asarray(obj), jnp.asarray(size, jnp.float64)
        cl, cr = jnp.asarray(det["left"].corners), jnp.asarray(det["right"].corners)
        ours = {}
        for name, fn, args in (("mono", mono.calibrate, (jobj, cl, jsize)),
                               ("stereo", stereo_calibration.calibrate, (jobj, cl, cr, jsize))):
            compiled, compile_s = _cpu(lambda f=fn, a=args: f.lower(*a).compile(
                compiler_options=options))
            jax.block_until_ready(compiled(*args))
            result, solve_s = _cpu(lambda c=compiled, a=args: jax.tree.map(np.asarray, c(*a)),
                                   REPEATS)
            ours[name] = solve_s
            print(f"{name}: compile {compile_s:.1f} CPU s; solve {solve_s * 1e3:.1f} CPU ms, "
                  f"{int(result.iterations)} LM steps, RMS {float(result.rms):.12f}")

    def cv_stereo():
        _, k1, d1, _, _ = cv2.calibrateCamera(o32, c32["left"], size, None, None)
        _, k2, d2, _, _ = cv2.calibrateCamera(o32, c32["right"], size, None, None)
        return cv2.stereoCalibrate(o32, c32["left"], c32["right"], k1, d1, k2, d2, size,
                                   flags=cv2.CALIB_USE_INTRINSIC_GUESS,
                                   criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100,
                                             1e-12))
    _, cv_mono = _cpu(lambda: cv2.calibrateCamera(o32, c32["left"], size, None, None), REPEATS)
    _, cv_pair = _cpu(cv_stereo, REPEATS)
    print(f"cv2: mono {cv_mono * 1e3:.1f} CPU ms (jvtrack/cv2 {ours['mono'] / cv_mono:.2f}), "
          f"mono + mono + stereo {cv_pair * 1e3:.1f} CPU ms (jvtrack/cv2 "
          f"{ours['stereo'] / cv_pair:.2f})")


if __name__ == "__main__":
    args = sys.argv[1:]
    xla = [args[i + 1] for i, a in enumerate(args) if a == "--xla"]
    positional = [a for i, a in enumerate(args)
                  if not a.startswith("--") and (i == 0 or args[i - 1] != "--xla")]
    main(Path(positional[0]) if positional else shared_data.path("calibration",
                                                                 "opencv_stereo_9x6"), xla)
