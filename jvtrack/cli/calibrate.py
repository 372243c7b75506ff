"""``jvtrack calibrate mono|stereo``: chessboard calibration from image files.

Output fields are a contract (relied on by users and tests):

- ``calibrate mono IMAGES... --board 9x6 --square 1.0 --out F.json`` writes
  ``{"rms", "K", "dist", "image_size", "views", "covariance"}`` (plus ``"failed"``,
  ``"converged"``): K 3x3, dist [k1, k2, p1, p2, k3], image_size [width, height], views a list
  of ``{"image", "rms", "rvec", "tvec"}``, covariance ``{"parameters", "matrix", "std"}`` of
  [fx, fy, cx, cy, k1, k2, p1, p2, k3].
- ``calibrate stereo --left L... --right R... --board 9x6 --square 1.0 --out F.json
  [--plot PNG] [--yaml F.yml]`` writes ``{"rms", "left": {"K", "dist", "rms"}, "right": {...},
  "R", "T"}`` (plus ``"E"``, ``"F"``, ``"image_size"``, ``"views"``, ``"failed"``,
  ``"covariance"``, ``"converged"``); R, T map left-camera to right-camera coordinates as
  cv2.stereoCalibrate. ``--plot`` draws per-view reprojection errors (views named by their image
  files; any type matplotlib writes: .png, .pdf, .svg, ...); ``--yaml`` writes OpenCV
  FileStorage YAML (K1, D1, K2, D2, R, T, E, F, R1, R2, P1, P2, Q, image_width, image_height,
  rms) through cv2.FileStorage.

Bad input raises ValueError with the problem (the jvtrack CLI prints it and exits with 2);
the output paths are checked before the images are read. Images where the board is not found
are reported (how many, and which), with a warning on stderr. Degenerate stereo calibrations
are refused (``stereo_calibration.check_views`` and ``check_rig``): one image given for both
cameras, a baseline too short to measure depth at the boards' distance, an R that is not a
rotation.
"""

import json
import sys
from pathlib import Path

import numpy as np

from jvtrack.cli import outputs, progress

_PARAMETERS = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"]


def register(subparsers) -> None:
    """Add ``calibrate`` (with ``mono`` and ``stereo``) to an argparse subparsers object."""
    p = subparsers.add_parser(
        "calibrate", help="chessboard camera calibration (mono or stereo)",
        description="Calibrate one camera or a stereo pair from chessboard images.",
    )
    sub = p.add_subparsers(dest="calibrate_command", required=True)

    m = sub.add_parser(
        "mono", help="calibrate one camera",
        description="Zhang's closed form + Levenberg-Marquardt over intrinsics, 5 distortion "
                    "coefficients and every view's pose.",
    )
    m.add_argument("images", nargs="*", help="chessboard image files")
    _board_args(m)
    m.set_defaults(func=run_mono)

    s = sub.add_parser(
        "stereo", help="calibrate a stereo pair",
        description="Mono calibration of each camera, then one Levenberg-Marquardt over both "
                    "cameras and their relative pose. Images pair up by position.",
    )
    s.add_argument("--left", nargs="+", default=[], help="left-camera chessboard images")
    s.add_argument("--right", nargs="+", default=[], help="right-camera chessboard images")
    _board_args(s)
    s.add_argument("--plot", help="image file (.png, .pdf, .svg, ...) for a bar plot of each "
                                  "view's reprojection error, views named by their files")
    s.add_argument("--yaml", help="also write OpenCV FileStorage YAML to this file (.yml, .yaml)")
    s.set_defaults(func=run_stereo)


def _board_args(p):
    p.add_argument("--board", default="9x6", help="inner corners COLSxROWS (default: 9x6)")
    p.add_argument("--square", type=float, default=1.0,
                   help="square size; T is reported in this unit (default: 1.0)")
    p.add_argument("--out", required=True, help="JSON file to write")


def _to_opencv(intrinsics):
    """float64 (K (3, 3), dist (5,)) numpy arrays (jax would round to float32 without x64)."""
    import jax

    from jvtrack.calibration import camera

    with jax.enable_x64(True):
        return tuple(np.asarray(a) for a in camera.to_opencv(np.asarray(intrinsics)))


def _covariance_json(cov):
    cov = np.asarray(cov)
    return {
        "parameters": _PARAMETERS,
        "matrix": cov.tolist(),
        "std": np.sqrt(np.clip(np.diag(cov), 0.0, None)).tolist(),
    }


def _too_few(what, found, failed):
    names = ", ".join(failed) if failed else "none"
    return ValueError(
        f"{what}: the board was found in {found} view(s), at least 3 are needed; "
        f"detection failed in: {names}"
    )


def _detect(paths, board, side=""):
    """chessboard.detect with a progress bar counting images."""
    from jvtrack.calibration import chessboard

    desc = f"finding the {board.cols}x{board.rows} board" + (f" ({side})" if side else "")
    with progress.bar(list(map(str, paths)), desc=desc, unit="image") as images:
        return chessboard.detect(images, board)


def _report_rejected(what, total, kept, failed, board, command):
    """Print how many views were used and which were rejected (the board not found in them);
    warn on stderr when any was: a wrong --board often still matches most views (8x6 finds
    part of a 9x6 board in most images), so the only sign of it is a view or two rejected.
    ``command``: the subcommand the warning names (``mono`` or ``stereo``)."""
    names = ", ".join(Path(f).name for f in failed)
    print(f"{what}: {kept} of {total} views used"
          + (f"; rejected {total - kept}, the {board.cols}x{board.rows} board not found in: "
             f"{names}" if total > kept else ""))
    if total > kept:
        print(f"jvtrack calibrate {command}: warning: the {board.cols}x{board.rows} board was not "
              f"found in {total - kept} of {total} views; check --board (inner corners COLSxROWS, "
              "one less than the squares per row and column)", file=sys.stderr)


def run_mono(args) -> int:
    """Handler of ``calibrate mono``; returns 0, raises ValueError on bad input."""
    from jvtrack.calibration import chessboard, mono
    from jvtrack.calibration.compilation_cache import enable_compilation_cache

    board = chessboard.parse_board(args.board, square=args.square)
    out_path = outputs.check_file(args.out)
    if not args.images:
        raise ValueError("calibrate mono: no images given")
    enable_compilation_cache()
    det = _detect(args.images, board)
    if len(det.found) < mono.MIN_VIEWS:
        raise _too_few("calibrate mono", len(det.found), det.failed)
    _report_rejected("mono", len(args.images), len(det.found), det.failed, board, "mono")
    with progress.ticking(f"calibrating ({len(det.found)} views, Levenberg-Marquardt)"):
        result = mono.calibrate_views(
            board.object_points(), det.corners, det.image_size, names=det.found
        )
    k, dist = _to_opencv(result.intrinsics)
    views = [
        {"image": name, "rms": float(e), "rvec": r.tolist(), "tvec": t.tolist()}
        for name, e, r, t in zip(det.found, result.per_view_rms, result.rvecs, result.tvecs)
    ]
    out = {
        "rms": float(result.rms),
        "K": k.tolist(),
        "dist": dist.tolist(),
        "image_size": list(det.image_size),
        "views": views,
        "covariance": _covariance_json(result.covariance),
        "failed": det.failed,
        "converged": bool(result.converged),
    }
    _write_json(out_path, out)
    print(f"mono: {len(det.found)} views, RMS {out['rms']:.4f} px, fx {k[0, 0]:.2f} "
          f"fy {k[1, 1]:.2f} cx {k[0, 2]:.2f} cy {k[1, 2]:.2f}; wrote {args.out}")
    return 0


def _pairs(left, right, board):
    """Detect in both lists; keep pairs found in both. Returns (corners_l, corners_r, names,
    failed, image_size)."""

    if not left or not right:
        raise ValueError("calibrate stereo: give image files with both --left and --right")
    if len(left) != len(right):
        raise ValueError(
            f"calibrate stereo: --left has {len(left)} images but --right has {len(right)}; "
            "they pair up by position"
        )
    det_l, det_r = _detect(left, board, "left"), _detect(right, board, "right")
    if det_l.image_size != det_r.image_size:
        raise ValueError(
            f"calibrate stereo: left images are {det_l.image_size} but right images are "
            f"{det_r.image_size}"
        )
    index_l = {name: i for i, name in enumerate(det_l.found)}
    index_r = {name: i for i, name in enumerate(det_r.found)}
    keep = [(a, b) for a, b in zip(map(str, left), map(str, right))
            if a in index_l and b in index_r]
    failed = det_l.failed + det_r.failed
    if len(keep) < 3:
        raise _too_few("calibrate stereo (pairs with the board in both images)", len(keep), failed)
    _report_rejected("stereo (pairs with the board in both images)", len(left), len(keep), failed,
                     board, "stereo")
    cl = np.stack([det_l.corners[index_l[a]] for a, _ in keep])
    cr = np.stack([det_r.corners[index_r[b]] for _, b in keep])
    return cl, cr, keep, failed, det_l.image_size


def run_stereo(args) -> int:
    """Handler of ``calibrate stereo``; returns 0, raises ValueError on bad input."""
    import jax
    import jax.numpy as jnp

    from jvtrack.calibration import chessboard, epipolar, stereo_calibration
    from jvtrack.calibration.compilation_cache import enable_compilation_cache

    board = chessboard.parse_board(args.board, square=args.square)
    out_path = outputs.check_file(args.out)
    if args.plot:
        outputs.check_file(args.plot, option="--plot", suffixes=outputs.plot_suffixes())
    if args.yaml:
        outputs.check_file(args.yaml, option="--yaml", suffixes=(".yml", ".yaml"))
    cl, cr, pairs, failed, size = _pairs(args.left, args.right, board)
    enable_compilation_cache()
    with progress.ticking(f"calibrating the pair ({len(pairs)} views, Levenberg-Marquardt)"):
        result = stereo_calibration.calibrate_views(
            board.object_points(), cl, cr, size,
            names=[f"{Path(a).name} / {Path(b).name}" for a, b in pairs])
    kl, dl = _to_opencv(result.intrinsics_left)
    kr, dr = _to_opencv(result.intrinsics_right)
    with jax.enable_x64(True):
        il, ir = jnp.asarray(result.intrinsics_left), jnp.asarray(result.intrinsics_right)
        r, t = jnp.asarray(result.R), jnp.asarray(result.T)
        e = np.asarray(epipolar.essential(r, t))
        f = np.asarray(epipolar.fundamental(il, ir, r, t))
        rect = jax.tree_util.tree_map(
            np.asarray, epipolar.rectify(il, ir, r, t, jnp.asarray(size, dtype=jnp.float64))
        )
    views = [
        {"left": a, "right": b, "rms_left": float(e_l), "rms_right": float(e_r)}
        for (a, b), (e_l, e_r) in zip(pairs, result.per_view_rms)
    ]
    out = {
        "rms": float(result.rms),
        "left": {"K": kl.tolist(), "dist": dl.tolist(), "rms": float(result.rms_left)},
        "right": {"K": kr.tolist(), "dist": dr.tolist(), "rms": float(result.rms_right)},
        "R": np.asarray(result.R).tolist(),
        "T": np.asarray(result.T).tolist(),
        "E": e.tolist(),
        "F": f.tolist(),
        "image_size": list(size),
        "views": views,
        "failed": failed,
        "covariance": {
            "parameters": [f"left_{n}" for n in _PARAMETERS] + [f"right_{n}" for n in _PARAMETERS]
            + ["rvec_x", "rvec_y", "rvec_z", "T_x", "T_y", "T_z"],
            "matrix": np.asarray(result.covariance).tolist(),
        },
        "converged": bool(result.converged),
    }
    _write_json(out_path, out)
    if args.plot:
        labels = [f"{Path(a).stem}\n{Path(b).stem}" for a, b in pairs]
        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        views_figure(labels, result.per_view_rms, result.rms).savefig(args.plot, dpi=100)
    if args.yaml:
        _write_yaml(args.yaml, kl, dl, kr, dr, result, e, f, rect, size)
    baseline = float(np.linalg.norm(result.T))
    print(f"stereo: {len(pairs)} pairs, RMS {out['rms']:.4f} px (left {out['left']['rms']:.4f}, "
          f"right {out['right']['rms']:.4f}), baseline {baseline:.4f}; wrote {args.out}")
    return 0


def _write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")


def views_figure(labels, per_view_rms, rms):
    """A matplotlib Figure: each view's left and right RMS reprojection error (px) as bars.

    Args:
      labels: V tick labels naming the views (their image files).
      per_view_rms: (V, 2) float left and right RMS per view, px; rms: () overall RMS, px.
    """
    # A bare Figure renders with the Agg canvas and leaves pyplot's backend (notebooks) alone.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    errs = np.asarray(per_view_rms)
    x = np.arange(errs.shape[0])
    fig = Figure(figsize=(max(4.0, 0.6 * len(x) + 2.0), 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.bar(x - 0.2, errs[:, 0], width=0.4, label="left")
    ax.bar(x + 0.2, errs[:, 1], width=0.4, label="right")
    ax.axhline(float(rms), color="k", linestyle="--", linewidth=1,
               label=f"overall {float(rms):.3f}")
    ax.set_ylabel("RMS reprojection error (px)")
    ax.set_xticks(x, list(labels), rotation=90, fontsize=7)
    ax.legend()
    fig.tight_layout()
    return fig


def _write_yaml(path, kl, dl, kr, dr, result, e, f, rect, size):
    import cv2

    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    if not fs.isOpened():
        raise ValueError(f"--yaml: cannot open {path} for writing")
    fs.write("image_width", int(size[0]))
    fs.write("image_height", int(size[1]))
    fs.write("rms", float(result.rms))
    for name, value in [
        ("K1", kl), ("D1", dl.reshape(1, -1)), ("K2", kr), ("D2", dr.reshape(1, -1)),
        ("R", np.asarray(result.R)), ("T", np.asarray(result.T).reshape(3, 1)), ("E", e), ("F", f),
        ("R1", rect.R1), ("R2", rect.R2), ("P1", rect.P1), ("P2", rect.P2), ("Q", rect.Q),
    ]:
        fs.write(name, np.ascontiguousarray(value, dtype=np.float64))
    fs.release()
