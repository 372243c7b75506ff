"""``jvtrack demo | track | eval | sweep``: tracking from the command line.

Output files (a contract): ``demo`` writes ``demo.mp4``, ``boxes.txt`` and the report of
:func:`jvtrack.report.write_report` (``success.png``, ``precision.png``, ``metrics.json``,
``metrics.md``) into ``--out``; ``track`` writes ``<name>_<method>.txt`` (OTB text, 1-based) and
``<name>_<method>.mp4``; ``eval`` writes ``<name>_<method>.txt`` per sequence and the report;
``sweep`` writes ``sweep.md``, ``sweep.json`` and ``sweep.png``.
"""
from __future__ import annotations

import sys
from pathlib import Path

from jvtrack.trackers import METHODS


def register(subparsers) -> None:
    """Add ``demo``, ``track``, ``eval`` and ``sweep`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "demo", help="track the embedded synthetic sequence and write a report",
        description="Run a tracker on the built-in synthetic sequence (no data needed) and "
                    "write an annotated video, precision/success plots and metrics into --out.")
    p.add_argument("--out", default="jvtrack-demo", help="output folder (default: jvtrack-demo)")
    _add_method(p)
    p.set_defaults(func=run_demo)

    p = subparsers.add_parser(
        "track", help="track a target in a video or image folder",
        description="Track from SOURCE (a video file, a folder of images, or an OTB/VOT "
                    "sequence folder) and write the boxes in OTB text format (1-based).")
    p.add_argument("source", help="video file, image folder or sequence folder")
    p.add_argument("--box", help="first-frame box x,y,w,h (0-based px); "
                                 "default: the sequence's ground truth")
    p.add_argument("--out", default="jvtrack-track", help="output folder")
    p.add_argument("--no-video", dest="video", action="store_false",
                   help="skip the annotated video")
    _add_method(p)
    p.set_defaults(func=run_track)

    p = subparsers.add_parser(
        "eval", help="OTB one-pass evaluation over sequence folders",
        description="Evaluate on one sequence folder or a folder of them (OTB, UAV123, VOT "
                    "layouts): success/precision curves, AUC, precision@20, FPS.")
    p.add_argument("dirs", nargs="+", help="sequence folders or folders of sequence folders")
    p.add_argument("--out", default="jvtrack-eval", help="output folder")
    _add_method(p)
    p.set_defaults(func=run_eval)

    p = subparsers.add_parser(
        "sweep", help="grid of hyper-parameters in one vmapped call",
        description="Run every combination of the given parameter values over the sequences "
                    "in one compiled, vmapped call; write a table and a plot of AUC per setting.")
    p.add_argument("dirs", nargs="+", help="sequence folders or folders of sequence folders")
    p.add_argument("--param", action="append", required=True, metavar="NAME=v1,v2,...",
                   help="a numeric parameter of the tracker and its values (repeatable)")
    p.add_argument("--out", default="jvtrack-sweep", help="output folder")
    _add_method(p)
    p.set_defaults(func=run_sweep)


def _add_method(p):
    p.add_argument("--method", choices=METHODS, default="color",
                   help="tracking method (default: color)")


def run_demo(args) -> int:
    """Handler of ``demo``."""
    from jvtrack import api, evaluation, report, sequences, synthetic, video

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seq = synthetic.make_sequence()
    t, h, w = seq.frames.shape[:3]
    print(f"synthetic sequence: {t} frames of {w}x{h}")
    verdict = api.trackability(seq.frames[0], seq.boxes[0], method=args.method)
    print(f"track-ability at init: {verdict}")
    timed = api.track_timed(seq.frames, seq.boxes[0], method=args.method)
    metrics = evaluation.sequence_metrics(timed.boxes, seq.boxes)
    result = report.SequenceResult("synthetic", timed.boxes, seq.boxes, metrics, timed.fps)
    report.write_report(out, {args.method: [result]})
    video.write_annotated_video(out / "demo.mp4", seq.frames, timed.boxes, gt=seq.boxes)
    sequences.write_boxes(out / "boxes.txt", timed.boxes)
    print(f"{args.method}: AUC {float(metrics.auc):.3f}  "
          f"precision@20 {float(metrics.precision20):.3f}  "
          f"{timed.fps:.0f} FPS tracking-only (compile {timed.compile_s:.1f} s)")
    print(f"wrote {out}/demo.mp4, plots, metrics.json, metrics.md")
    return 0


def run_track(args) -> int:
    """Handler of ``track``."""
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


def run_eval(args) -> int:
    """Handler of ``eval``."""
    from jvtrack import api, evaluation, report, sequences

    seqs = sequences.find_sequences(args.dirs)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for seq in _progress(seqs, desc=f"eval {args.method}"):
        frames = sequences.load_frames(seq)
        timed = api.track_timed(frames, seq.boxes[0], method=args.method)
        metrics = evaluation.sequence_metrics(timed.boxes, seq.boxes)
        results.append(report.SequenceResult(seq.name, timed.boxes, seq.boxes, metrics,
                                             timed.fps))
        sequences.write_boxes(out / f"{seq.name}_{args.method}.txt", timed.boxes)
    report.write_report(out, {args.method: results})
    print(report.markdown_table({args.method: results}))
    print(f"wrote {out}")
    return 0


def run_sweep(args) -> int:
    """Handler of ``sweep``: the sequences under ``dirs``, the ``--param`` grid, the table
    printed and written with :func:`jvtrack.sweeps.write_sweep`."""
    from jvtrack import sequences, sweeps

    grid = {}
    for item in args.param:
        name, _, values = item.partition("=")
        try:
            grid[name] = [float(v) for v in values.split(",")]
        except ValueError:
            raise SystemExit(f"--param {item!r}: expected NAME=v1,v2,... with numbers") from None
        if not name or not grid[name]:
            raise SystemExit(f"--param {item!r}: expected NAME=v1,v2,...")
    seqs = sequences.find_sequences(args.dirs)
    result = sweeps.sweep(seqs, args.method, grid)
    paths = sweeps.write_sweep(result, Path(args.out))
    print(sweeps.markdown_table(result))
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0
