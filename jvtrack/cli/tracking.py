"""``jvtrack demo | track | eval | sweep``: tracking from the command line.

Output files (a contract): ``demo`` writes ``demo.mp4``, ``boxes.txt`` and the report of
:func:`jvtrack.evaluation_report.write_report` (``success.png``, ``precision.png``,
``metrics.json``, ``metrics.md``) into ``--out``; ``track`` writes ``<name>_<method>.txt`` (OTB
text, 1-based) and ``<name>_<method>.mp4``; ``eval`` writes ``<name>_<method>.txt`` per sequence
and the report; ``sweep`` writes ``sweep.md``, ``sweep.json`` and ``sweep.png``. Every output
path is checked before the work starts, and files are written only once the work is done.
"""
from __future__ import annotations

import numpy as np

from jvtrack.cli import outputs, progress
from jvtrack.trackers import METHODS

REPORT_FILES = ("success.png", "precision.png", "metrics.md", "metrics.json")
SWEEP_FILES = ("sweep.md", "sweep.json", "sweep.png")
VIDEO_BOXES = ("The video shows the tracker's box in red and the ground truth in green, named "
               "in a legend in its top-left corner.")


def register(subparsers) -> None:
    """Add ``demo``, ``track``, ``eval`` and ``sweep`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "demo", help="track the embedded synthetic sequence and write a report",
        description="Run a tracker on the built-in synthetic sequence (no data needed) and "
                    "write an annotated video (demo.mp4), precision/success plots and metrics "
                    "into --out. " + VIDEO_BOXES)
    p.add_argument("--out", default="jvtrack-demo", help="output folder (default: jvtrack-demo)")
    _add_method(p)
    p.set_defaults(func=run_demo)

    p = subparsers.add_parser(
        "track", help="track a target in a video or image folder",
        description="Track from SOURCE (a video file, a folder of images, or an OTB/VOT "
                    "sequence folder) and write the boxes in OTB text format (1-based) and an "
                    "annotated video. " + VIDEO_BOXES + " (The ground truth is drawn when "
                    "SOURCE is a sequence folder tracked from its own first box.)")
    p.add_argument("source", help="video file, image folder or sequence folder")
    p.add_argument("--box", help="first-frame box x,y,w,h (0-based px; negative values are fine, "
                                 "as in --box -20,-20,30,30); default: the sequence's ground "
                                 "truth")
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
        "sweep", help="grid of hyper-parameters, scored as eval scores them",
        description="Track the sequences under every combination of the given parameter values "
                    "(each run gives exactly the boxes of `jvtrack track` with that setting, and "
                    "eval's scores; the runs share one compile per frame size and run in "
                    "threads); write a table and a plot of AUC per setting.")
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
    from jvtrack import api, evaluation, evaluation_report, sequences, synthetic, video

    out = outputs.check_folder(args.out, names=REPORT_FILES + ("demo.mp4", "boxes.txt"))
    seq = synthetic.make_sequence()
    t, h, w = seq.frames.shape[:3]
    print(f"synthetic sequence: {t} frames of {w}x{h}")
    _print_trackability(seq.frames, seq.boxes, args.method)
    timed = api.track_timed(seq.frames, seq.boxes[0], method=args.method)
    metrics = evaluation.sequence_metrics(timed.boxes, seq.boxes)
    result = evaluation_report.SequenceResult("synthetic", timed.boxes, seq.boxes, metrics,
                                              timed.fps)
    evaluation_report.write_report(out, {args.method: [result]})
    video.write_annotated_video(out / "demo.mp4", seq.frames, timed.boxes, gt=seq.boxes)
    sequences.write_boxes(out / "boxes.txt", timed.boxes)
    print(f"{args.method}: AUC {float(metrics.auc):.3f}  "
          f"precision@20 {float(metrics.precision20):.3f}  "
          f"{timed.fps:.0f} FPS tracking-only (compile {timed.compile_s:.1f} s)")
    print(f"wrote {out}/demo.mp4, plots, metrics.json, metrics.md")
    return 0


def _print_trackability(frames, boxes, method) -> None:
    """The first frame's track-ability, and the lowest along the ground truth: the score rates
    one frame (how distinct the target is there), so it cannot foresee a later stretch where the
    target is hard to tell from its surroundings. Every frame is scored in one jitted, vmapped
    call of the tracker's ``trackability``."""
    import functools

    import jax
    import jax.numpy as jnp

    from jvtrack.trackers import get_tracker
    from jvtrack.trackers.trackability import describe

    tracker = get_tracker(method)
    weights = tracker.load_weights() if tracker.load_weights is not None else None
    score = functools.partial(tracker.trackability, config=tracker.default_config,
                              params=tracker.default_params(), weights=weights)
    every = jax.jit(jax.vmap(score, in_axes=(0, 0, None)))(
        frames, jnp.asarray(boxes, jnp.float32), jnp.asarray(frames.shape[1:3], jnp.int32))
    low = int(np.argmin(np.asarray(every.score)[1:])) + 1
    at = lambda t: describe(jax.tree.map(lambda a: a[t], every))
    print(f"track-ability at init: {at(0)} (a prediction from frame 0 alone); lowest along the "
          f"ground truth: {at(low)} at frame {low}")


def run_track(args) -> int:
    """Handler of ``track``."""
    from jvtrack import api, sequences, video

    outputs.check_folder(args.out)
    seq = sequences.load_sequence(args.source, box=args.box)
    name = f"{seq.name}_{args.method}"
    written = (f"{name}.txt", f"{name}.mp4") if args.video else (f"{name}.txt",)
    out = outputs.check_folder(args.out, names=written)
    box = seq.boxes[0]
    first = next(sequences.iter_frames(seq))
    print(f"track-ability at init: {api.trackability(first, box, method=args.method)}")
    frames = progress.bar(sequences.iter_frames(seq), total=seq.num_frames,
                          desc=f"tracking {seq.name} ({args.method})", unit="frame")
    kept = []
    with frames:
        boxes = api.track(_keep(frames, kept) if args.video else frames, box, method=args.method)
    sequences.write_boxes(out / f"{name}.txt", boxes)
    print(f"tracked {len(boxes)} frames; wrote {out / f'{name}.txt'}")
    if args.video:
        gt = seq.boxes if np.isfinite(seq.boxes[1:]).any() else None  # a folder's ground truth
        path = out / f"{name}.mp4"
        with progress.bar(kept, desc=f"writing {path.name}", unit="frame") as annotated:
            video.write_annotated_video(path, annotated, boxes, gt=gt)
        print(f"wrote {path}")
    return 0


def _keep(frames, kept):
    for f in frames:
        kept.append(f)
        yield f


def run_eval(args) -> int:
    """Handler of ``eval``."""
    from jvtrack import api, evaluation, evaluation_report, sequences

    outputs.check_folder(args.out)
    seqs = sequences.find_sequences(args.dirs)
    names = [f"{seq.name}_{args.method}.txt" for seq in seqs]
    out = outputs.check_folder(args.out, names=REPORT_FILES + tuple(names))
    results = []
    for seq in progress.bar(seqs, desc=f"eval {args.method}", unit="sequence"):
        frames = sequences.load_frames(seq)
        timed = api.track_timed(frames, seq.boxes[0], method=args.method)
        metrics = evaluation.sequence_metrics(timed.boxes, seq.boxes)
        results.append(evaluation_report.SequenceResult(seq.name, timed.boxes, seq.boxes, metrics,
                                             timed.fps))
    for name, result in zip(names, results):
        sequences.write_boxes(out / name, result.boxes)
    evaluation_report.write_report(out, {args.method: results})
    print(evaluation_report.markdown_table({args.method: results}))
    print(f"wrote {out}")
    return 0


def parse_params(items) -> dict[str, list[float]]:
    """``--param NAME=v1,v2,...`` values as ``{NAME: [v1, v2, ...]}``.

    Raises:
      ValueError: an item without a name or with a value that is not a number.
    """
    grid = {}
    for item in items:
        name, sep, values = item.partition("=")
        try:
            grid[name] = [float(v) for v in values.split(",")]
        except ValueError:
            raise ValueError(f"--param {item!r}: expected NAME=v1,v2,... with numbers") from None
        if not name or not sep:
            raise ValueError(f"--param {item!r}: expected NAME=v1,v2,...")
    return grid


def run_sweep(args) -> int:
    """Handler of ``sweep``: the sequences under ``dirs``, the ``--param`` grid, the table
    printed and written with :func:`jvtrack.sweeps.write_sweep`."""
    from jvtrack import sequences, sweeps
    from jvtrack.trackers import get_tracker

    grid = parse_params(args.param)
    _, settings = sweeps.param_grid(get_tracker(args.method).default_params(), grid)
    out = outputs.check_folder(args.out, names=SWEEP_FILES)
    seqs = sequences.find_sequences(args.dirs)
    loaded = [(seq.name, sequences.load_frames(seq), seq.boxes)
              for seq in progress.bar(seqs, desc="loading", unit="sequence")]
    frames = sum(len(boxes) for _, _, boxes in loaded)
    with progress.ticking(f"sweep: {len(settings)} settings x {len(loaded)} sequences "
                          f"({len(settings) * frames} frames), compiling and tracking"):
        result = sweeps.sweep(loaded, grid, method=args.method)
    paths = sweeps.write_sweep(result, out)
    print(sweeps.markdown_table(result))
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0
