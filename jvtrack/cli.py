"""The ``jvtrack`` command line: demo, track, eval, sweep, calibrate and ba."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jvtrack.trackers import METHODS

DESCRIPTION = """\
jvtrack: visual object tracking and stereo 3D tracking in pure, jit-compiled JAX.

  jvtrack demo --out demo            track the embedded synthetic sequence, write video/plots/metrics
  jvtrack track VIDEO --box x,y,w,h  track a target in a video, image folder or sequence folder
  jvtrack eval DATA/tracking         OTB one-pass evaluation over sequence folders
  jvtrack sweep DIR --param NAME=a,b hyper-parameter grid in one vmapped call
  jvtrack calibrate mono|stereo ...  chessboard camera calibration
  jvtrack ba PROBLEM.txt             bundle adjustment of a BAL problem
"""


def _add_method(p):
    p.add_argument("--method", choices=METHODS, default="color", help="tracking method (default: color)")


def cmd_demo(args) -> int:
    from jvtrack import api, evaluation, report, sequences, synthetic, video

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seq = synthetic.make_sequence()
    print(f"synthetic sequence: {seq.frames.shape[0]} frames of {seq.frames.shape[2]}x{seq.frames.shape[1]}")
    print(f"track-ability at init: {api.trackability(seq.frames[0], seq.boxes[0], method=args.method)}")
    timed = api.track_timed(seq.frames, seq.boxes[0], method=args.method)
    metrics = evaluation.sequence_metrics(timed.boxes, seq.boxes)
    result = report.SequenceResult("synthetic", timed.boxes, seq.boxes, metrics, timed.fps)
    report.write_report(out, {args.method: [result]})
    video.write_annotated_video(out / "demo.mp4", seq.frames, timed.boxes, gt=seq.boxes)
    sequences.write_boxes(out / "boxes.txt", timed.boxes)
    print(f"{args.method}: AUC {float(metrics.auc):.3f}  precision@20 {float(metrics.precision20):.3f}  "
          f"{timed.fps:.0f} FPS tracking-only (compile {timed.compile_s:.1f} s)")
    print(f"wrote {out}/demo.mp4, plots, metrics.json, metrics.md")
    return 0


def cmd_track(args) -> int:
    from jvtrack import api, sequences, video

    seq = sequences.load_sequence(args.source, box=args.box)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    box = seq.boxes[0]
    first = next(sequences.iter_frames(seq))
    print(f"track-ability at init: {api.trackability(first, box, method=args.method)}")
    n = len(seq.frame_paths) or None
    frames = _progress(sequences.iter_frames(seq), total=n, desc=f"{seq.name} ({args.method})")
    kept = []
    boxes = api.track(_keep(frames, kept) if args.video else frames, box, method=args.method)
    sequences.write_boxes(out / f"{seq.name}_{args.method}.txt", boxes)
    print(f"tracked {len(boxes)} frames; wrote {out / f'{seq.name}_{args.method}.txt'}")
    if args.video:
        path = out / f"{seq.name}_{args.method}.mp4"
        video.write_annotated_video(path, kept, boxes)
        print(f"wrote {path}")
    return 0


def _keep(frames, kept):
    for f in frames:
        kept.append(f)
        yield f


def _progress(iterable, *, total=None, desc=""):
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit="frame", leave=False, file=sys.stderr)


def cmd_eval(args) -> int:
    from jvtrack import api, evaluation, report, sequences

    seqs = sequences.find_sequences(args.dirs)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for seq in _progress(seqs, desc=f"eval {args.method}"):
        frames = sequences.load_frames(seq)
        timed = api.track_timed(frames, seq.boxes[0], method=args.method)
        metrics = evaluation.sequence_metrics(timed.boxes, seq.boxes)
        results.append(report.SequenceResult(seq.name, timed.boxes, seq.boxes, metrics, timed.fps))
        sequences.write_boxes(out / f"{seq.name}_{args.method}.txt", timed.boxes)
    report.write_report(out, {args.method: results})
    print(report.markdown_table({args.method: results}))
    print(f"wrote {out}")
    return 0


def cmd_sweep(args) -> int:
    from jvtrack.sweeps import run_sweep_command

    grid = {}
    for item in args.param:
        name, _, values = item.partition("=")
        try:
            grid[name] = [float(v) for v in values.split(",")]
        except ValueError:
            raise SystemExit(f"--param {item!r}: expected NAME=v1,v2,... with numbers") from None
        if not name or not grid[name]:
            raise SystemExit(f"--param {item!r}: expected NAME=v1,v2,...")
    run_sweep_command(args.dirs, args.method, grid, Path(args.out))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="jvtrack", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("demo", help="track the embedded synthetic sequence and write a report",
                       description="Run a tracker on the built-in synthetic sequence (no data needed) and "
                                   "write an annotated video, precision/success plots and metrics into --out.")
    p.add_argument("--out", default="jvtrack-demo", help="output folder (default: jvtrack-demo)")
    _add_method(p)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("track", help="track a target in a video or image folder",
                       description="Track from SOURCE (a video file, a folder of images, or an OTB/VOT "
                                   "sequence folder) and write the boxes in OTB text format (1-based).")
    p.add_argument("source", help="video file, image folder or sequence folder")
    p.add_argument("--box", help="first-frame box x,y,w,h (0-based px); "
                                                 "default: the sequence's ground truth")
    p.add_argument("--out", default="jvtrack-track", help="output folder")
    p.add_argument("--no-video", dest="video", action="store_false", help="skip the annotated video")
    _add_method(p)
    p.set_defaults(func=cmd_track)

    p = sub.add_parser("eval", help="OTB one-pass evaluation over sequence folders",
                       description="Evaluate on one sequence folder or a folder of them (OTB, UAV123, VOT "
                                   "layouts): success/precision curves, AUC, precision@20, FPS.")
    p.add_argument("dirs", nargs="+", help="sequence folders or folders of sequence folders")
    p.add_argument("--out", default="jvtrack-eval", help="output folder")
    _add_method(p)
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("sweep", help="grid of hyper-parameters in one vmapped call",
                       description="Run every combination of the given parameter values over the sequences "
                                   "in one compiled, vmapped call; write a table and a plot of AUC per setting.")
    p.add_argument("dirs", nargs="+", help="sequence folders or folders of sequence folders")
    p.add_argument("--param", action="append", required=True, metavar="NAME=v1,v2,...",
                   help="a numeric parameter of the tracker and its values (repeatable)")
    p.add_argument("--out", default="jvtrack-sweep", help="output folder")
    _add_method(p)
    p.set_defaults(func=cmd_sweep)

    from jvtrack.calibration import ba_cli, cli as calibration_cli

    calibration_cli.register(sub)
    ba_cli.register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as err:
        print(f"jvtrack {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
