"""``jvtrack demo | track | eval | sweep``: tracking from the command line.

Output files (a contract): ``demo`` writes ``demo.mp4``, ``boxes.txt`` and the report of
:func:`jvtrack.evaluation_report.write_report` (``success.png``, ``precision.png``,
``metrics.json``, ``metrics.md``) into ``--out``; ``track`` writes ``<name>_<method>.txt`` and
``<name>_<method>.mp4``; ``eval`` writes ``<name>_<method>.txt`` per sequence and the report;
``sweep`` writes ``sweep.md``, ``sweep.json`` and ``sweep.png``; with ``--ray``, ``eval`` and
``sweep`` also write each task's boxes under ``ray-tasks/`` as it finishes (the results a
stopped run resumes from, :mod:`jvtrack.distributed`). Every output path is checked before the
work starts, and the other files are written only once the work is done.

One box convention on the command line, ``--box-format`` (:data:`BOX_FORMATS`): ``otb`` (the
default) is 1-based, as the rows of an OTB ``groundtruth_rect.txt``, so a ground-truth row
copied into ``--box`` is the same box; ``zero`` is 0-based, as jvtrack's Python API. ``--box``
is read in it and the box files (``.txt``) are written in it, after a header line that says
which (:func:`jvtrack.sequences.write_boxes`), which jvtrack's readers honour (decision record
"The command line's box convention").

``--localizer`` and ``--weights`` choose the concept tracker's localizer
(:data:`jvtrack.trackers.concept.LOCALIZERS`; the default is its config's) and the trained
localizer's weights (``train-localizer``'s ``localizer.npz`` or, with ``--kind siamese``,
``siamese.npz``; default: the shipped ones under ``networks/weights/``).
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from jvtrack.cli import outputs, progress
from jvtrack.integrations import result_files
from jvtrack.trackers import METHODS, concept

# --box-format: one_based of each convention, and how the help and the output name it
BOX_FORMATS = {"otb": True, "zero": False}
BOX_FORMAT_WORDS = {"otb": "1-based, as OTB ground-truth rows", "zero": "0-based"}

REPORT_FILES = ("success.png", "precision.png", "metrics.md", "metrics.json")
SWEEP_FILES = ("sweep.md", "sweep.json", "sweep.png")
RAY_TASKS = "ray-tasks"  # --ray: the folder under --out of each task's results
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
    _add_box_format(p, "boxes.txt")
    add_method(p)
    p.set_defaults(func=run_demo)

    p = subparsers.add_parser(
        "track", help="track a target in a video or image folder",
        description="Track from SOURCE (a video file, a folder of images, or an OTB/VOT "
                    "sequence folder) and write the boxes as text (x,y,w,h per frame in "
                    "--box-format, 1-based OTB by default, after a header line that says which) "
                    "and an annotated video. " + VIDEO_BOXES + " (The ground truth is drawn "
                    "when SOURCE is a sequence folder tracked from its own first box.)")
    p.add_argument("source", help="video file, image folder or sequence folder")
    p.add_argument("--box", help="first-frame box x,y,w,h in px, in --box-format (default otb: "
                                 "1-based, so a row of groundtruth_rect.txt is the same box); "
                                 "negative values are fine, as in --box -20,-20,30,30; "
                                 "default: the sequence's ground truth")
    p.add_argument("--out", default="jvtrack-track", help="output folder")
    _add_box_format(p, "--box and the box file")
    p.add_argument("--no-video", dest="video", action="store_false",
                   help="skip the annotated video")
    p.add_argument("--live", action="store_true",
                   help="read a video file as a live stream (paced at its frame rate; frames "
                        "arriving while the tracker is busy are dropped and counted); a camera "
                        "index (0, 1, ...) or a URL (rtsp://, http://) is always live. Live "
                        "tracking writes <name>_<method>.txt row by row (frame,x,y,w,h,score,"
                        "lost) and no video")
    p.add_argument("--show", action="store_true",
                   help="live: show the frames and the box in a window (needs a display and "
                        "an OpenCV with GUI support; q or Esc stops)")
    add_method(p)
    p.set_defaults(func=run_track)

    p = subparsers.add_parser(
        "eval", help="OTB one-pass evaluation over sequence folders",
        description="Evaluate on one sequence folder or a folder of them (OTB, UAV123, VOT "
                    "layouts): success/precision curves, AUC, precision@20, FPS. --format "
                    "writes the boxes as a benchmark toolkit reads them (docs/toolkits.md).")
    p.add_argument("dirs", nargs="+", help="sequence folders or folders of sequence folders")
    p.add_argument("--out", default="jvtrack-eval", help="output folder")
    p.add_argument("--format", choices=("jvtrack",) + result_files.FORMATS, default="jvtrack",
                   help="box files: jvtrack (the default: <name>_<method>.txt with a header "
                        "line), otb (got10k's ExperimentOTB layout, with per-frame times), "
                        "got10k (<seq>/<seq>_001.txt), vot (baseline/<seq>/<seq>_001.txt, "
                        "always 0-based) or pysot (pysot-toolkit's results and dataset JSON)")
    _add_box_format(p, "the box files (not --format vot: VOT's are 0-based)", default=None)
    add_method(p)
    add_ray(p)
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
    add_method(p)
    add_ray(p)
    p.set_defaults(func=run_sweep)


def add_method(p):
    """--method, and the concept tracker's --localizer and --weights."""
    p.add_argument("--method", choices=METHODS, default="color",
                   help="tracking method (default: color)")
    p.add_argument("--localizer", choices=concept.LOCALIZERS,
                   help="the concept tracker's localizer (--method concept only): correlation "
                        "(the backbone's features correlated, as SiamFC), siamese (the same "
                        "with the trained adjust head, train-localizer --kind siamese), fused "
                        "(the backbone's and the head's features correlated together) or "
                        "regression (train-localizer's regression network); default: "
                        f"{concept.TRACKER.default_config.localizer}")
    p.add_argument("--weights", metavar="FILE",
                   help="the trained localizer's weights (--method concept --localizer "
                        "regression, siamese or fused), e.g. OUT/localizer.npz or "
                        "OUT/siamese.npz of "
                        "train-localizer; default: the shipped ones in networks/weights/")


def add_ray(p):
    """--ray [ADDRESS] and --ray-workers (:mod:`jvtrack.distributed`)."""
    p.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                   help="track on Ray (pip install \"jvtrack[ray]\"): on a local Ray started "
                        "for the run (no ADDRESS) or on the running cluster at ADDRESS (auto, "
                        "HOST:PORT, ray://HOST:10001); each task's boxes are written under "
                        f"OUT/{RAY_TASKS}/ as it finishes, so a stopped run resumes there")
    p.add_argument("--ray-workers", type=int, metavar="N",
                   help="with --ray: Ray actors, one CPU each (default: every CPU of the "
                        "local Ray or the cluster)")


def ray_cluster(args):
    """The :class:`jvtrack.distributed.Cluster` of ``--ray``, or None without it (ray is then
    never imported).

    Raises:
      ValueError: ``--ray-workers`` without ``--ray``, ray not installed, or no cluster at
        ADDRESS (:class:`jvtrack.distributed.RayUnavailable`).
    """
    if args.ray is None:
        if args.ray_workers is not None:
            raise ValueError("--ray-workers sets the Ray actors: add --ray")
        return None
    from jvtrack import distributed

    return distributed.connect(address=args.ray, workers=args.ray_workers)


def _add_box_format(p, what, *, default="otb"):
    """--box-format; ``default=None`` lets a handler tell a given value from the default
    (:func:`box_format`)."""
    p.add_argument("--box-format", choices=tuple(BOX_FORMATS), default=default,
                   help=f"box convention of {what}: otb (the default; 1-based: the top-left "
                        "pixel is 1,1, as in OTB's groundtruth_rect.txt) or zero (0-based: it "
                        "is 0,0, as in jvtrack's Python API)")


def box_format(args) -> str:
    """``--box-format``, ``otb`` when not given."""
    return "otb" if args.box_format is None else args.box_format


def tracker_options(args) -> dict:
    """``method``, ``config`` and ``weights`` for :mod:`jvtrack.api` from ``--method``,
    ``--localizer`` and ``--weights``; the concept tracker's networks are loaded here, and
    what is loaded is said on stderr first.

    Raises:
      ValueError: ``--localizer`` or ``--weights`` for a method without a localizer,
        ``--weights`` with the untrained correlation localizer, or a weights file that cannot be
        used.
    """
    from jvtrack.networks.weights import backbone_file

    if args.method != concept.TRACKER.name:
        if args.localizer is not None or args.weights is not None:
            flag = "--localizer" if args.localizer is not None else "--weights"
            raise ValueError(f"{flag} chooses the concept tracker's localizer; --method "
                             f"{args.method} has none (add --method concept)")
        return dict(method=args.method)
    config = concept.TRACKER.default_config
    if args.localizer is not None:
        config = dataclasses.replace(config, localizer=args.localizer)
    if args.weights is not None and config.localizer == "correlation":
        raise ValueError(f"--weights {args.weights}: a trained localizer's weights; the "
                         "correlation localizer has none (add --localizer regression, siamese or "
                         "fused)")
    head = config.localizer in concept.TRAINED_HEAD
    shipped = concept.SIAMESE_FILE if head else concept.LOCALIZER_FILE
    localizer = shipped if args.weights is None else Path(args.weights)
    if not localizer.is_file():
        raise ValueError(f"--weights {localizer}: file not found")
    print(f"concept tracker ({config.localizer} localizer): loading the EfficientNet-Lite0 "
          f"backbone ({backbone_file()}) and the localizer weights ({localizer})",
          file=sys.stderr, flush=True)
    given = {} if args.weights is None else (
        {"siamese_path": localizer} if head
        else {"localizer_path": localizer})
    try:
        weights = concept.load_weights(**given)
    except ValueError as err:
        raise ValueError(f"--weights {err}" if args.weights is not None else str(err)) from None
    return dict(method=args.method, config=config, weights=weights)


def user_box(text, box_format: str) -> np.ndarray:
    """``--box`` text in ``box_format`` as a (4,) float64 0-based ``[x, y, w, h]``.

    Raises:
      SequenceError: not 4 finite numbers of positive size (naming ``--box``).
    """
    from jvtrack.sequences.checks import parse_box

    box = parse_box(text, name="--box")
    if BOX_FORMATS[box_format]:
        box[:2] -= 1.0
    return box


def box_text(box, box_format: str) -> str:
    """A 0-based (4,) box as ``x,y,w,h`` in ``box_format``."""
    box = np.asarray(box, np.float64).copy()
    if BOX_FORMATS[box_format]:
        box[:2] += 1.0
    return ",".join(np.format_float_positional(v, precision=2, trim="-") for v in box)


def run_demo(args) -> int:
    """Handler of ``demo``."""
    from jvtrack import api, evaluation, evaluation_report, sequences, synthetic, video

    out = outputs.check_folder(args.out, names=REPORT_FILES + ("demo.mp4", "boxes.txt"))
    options = tracker_options(args)
    seq = synthetic.make_sequence()
    t, h, w = seq.frames.shape[:3]
    print(f"synthetic sequence: {t} frames of {w}x{h}")
    with progress.ticking(f"{args.method}: compiling and tracking"):
        trackability = _trackability_line(seq.frames, seq.boxes, options)
        timed = api.track_timed(seq.frames, seq.boxes[0], **options)
    print(trackability)
    metrics = evaluation.sequence_metrics(timed.boxes, seq.boxes)
    result = evaluation_report.SequenceResult("synthetic", timed.boxes, seq.boxes, metrics,
                                              timed.fps)
    evaluation_report.write_report(out, {args.method: [result]})
    video.write_annotated_video(out / "demo.mp4", seq.frames, timed.boxes, gt=seq.boxes)
    sequences.write_boxes(out / "boxes.txt", timed.boxes,
                          one_based=BOX_FORMATS[args.box_format])
    print(f"{args.method}: AUC {float(metrics.auc):.3f}  "
          f"precision@20 {float(metrics.precision20):.3f}  "
          f"{timed.fps:.0f} FPS tracking-only (compile {timed.compile_s:.1f} s)")
    print(f"wrote {out}/demo.mp4, plots, metrics.json, metrics.md")
    return 0


def _trackability_line(frames, boxes, options) -> str:
    """A line of the first frame's track-ability, and the lowest along the ground truth: the
    score rates one frame (how distinct the target is there), so it cannot foresee a later
    stretch where the target is hard to tell from its surroundings. Every frame is scored in one
    jitted, vmapped call of the tracker's ``trackability`` (``options`` of
    :func:`tracker_options`)."""
    import functools

    import jax
    import jax.numpy as jnp

    from jvtrack.trackers import get_tracker
    from jvtrack.trackers.trackability import describe

    tracker = get_tracker(options["method"])
    score = functools.partial(tracker.trackability,
                              config=options.get("config", tracker.default_config),
                              params=tracker.default_params(), weights=options.get("weights"))
    every = jax.jit(jax.vmap(score, in_axes=(0, 0, None)))(
        frames, jnp.asarray(boxes, jnp.float32), jnp.asarray(frames.shape[1:3], jnp.int32))
    low = int(np.argmin(np.asarray(every.score)[1:])) + 1
    at = lambda t: describe(jax.tree.map(lambda a: a[t], every))
    return (f"track-ability at init: {at(0)} (a prediction from frame 0 alone); lowest along "
            f"the ground truth: {at(low)} at frame {low}")


def run_track(args) -> int:
    """Handler of ``track``."""
    from jvtrack import api, sequences, video

    outputs.check_folder(args.out)
    source = live_source(args.source, live=args.live)
    if source is not None:
        return run_live(args, source)
    if args.show:
        raise ValueError("--show shows a live source: add --live (or give a camera index or "
                         "a URL)")
    box = None if args.box is None else user_box(args.box, args.box_format)
    source = Path(args.source)
    if box is None and source.exists() and not sequences.is_sequence_folder(source):
        what = "a video" if source.is_file() else "a folder without ground truth"
        raise ValueError(f"{source}: {what} needs the first box: add --box x,y,w,h "
                         f"({args.box_format}: {BOX_FORMAT_WORDS[args.box_format]})")
    options = tracker_options(args)
    seq = sequences.load_sequence(source, box=box)
    name = f"{seq.name}_{args.method}"
    written = (f"{name}.txt", f"{name}.mp4") if args.video else (f"{name}.txt",)
    out = outputs.check_folder(args.out, names=written)
    box = seq.boxes[0]
    print(f"first box x,y,w,h: {box_text(box, args.box_format)} ({args.box_format}: "
          f"{BOX_FORMAT_WORDS[args.box_format]})" + (" from the ground truth" if args.box is None
                                                     else ""))
    first = next(sequences.iter_frames(seq))
    desc = f"tracking {seq.name} ({args.method})"
    # A stream of two frames compiles what the whole stream runs (the same shapes), so the bar
    # below counts tracked frames only and its time left is the tracking's.
    with progress.ticking(f"{desc}: compiling"):
        trackability = api.trackability(first, box, **options)
        api.track(iter([first, first]), box, **options)
    print(f"track-ability at init: {trackability}")
    frames = progress.bar(sequences.iter_frames(seq), total=seq.num_frames, desc=desc,
                          unit="frame")
    with frames:
        boxes = api.track(frames, box, **options)
    sequences.write_boxes(out / f"{name}.txt", boxes, one_based=BOX_FORMATS[args.box_format])
    print(f"tracked {len(boxes)} frames; wrote {out / f'{name}.txt'} ({args.box_format} boxes)")
    if args.video:
        gt = seq.boxes if np.isfinite(seq.boxes[1:]).any() else None  # a folder's ground truth
        path = out / f"{name}.mp4"
        # decoded again rather than kept from tracking: memory stays that of a chunk
        with progress.bar(sequences.iter_frames(seq), total=len(boxes),
                          desc=f"writing {path.name}", unit="frame") as annotated:
            video.write_annotated_video(path, annotated, boxes, gt=gt)
        print(f"wrote {path}")
    return 0


LIVE_COLUMNS = "frame,x,y,w,h,score,lost"  # a live box file's columns (frame: 0-based index)
QUIT_KEYS = (ord("q"), 27)  # --show: q or Esc stops


def live_source(text: str, *, live: bool) -> int | str | None:
    """The live source ``track`` reads, or None for a file or folder tracked as a sequence:
    a camera index (digits that name no file), a URL (``scheme://...``), or with ``--live``
    the path as given."""
    if text.isdigit() and not Path(text).exists():
        return int(text)
    if "://" in text or live:
        return text
    return None


def run_live(args, source) -> int:
    """``track`` on a live source (:class:`jvtrack.video.LiveFrames`): the box of each frame
    claimed from the source is written (and flushed) as it comes; frames that arrive while the
    tracker is busy are dropped and counted. Every frame claimed is tracked in order by one
    :class:`jvtrack.Tracker`, compiled on the first frame before the loop."""
    from jvtrack import online, video

    if args.box is None:
        raise ValueError(f"a live source needs the first box: add --box x,y,w,h "
                         f"({args.box_format}: {BOX_FORMAT_WORDS[args.box_format]})")
    box = user_box(args.box, args.box_format)
    if isinstance(source, int):
        name = f"camera{source}"
    else:
        name = Path(source.split("://", 1)[-1].split("?", 1)[0]).stem or "stream"
    path = outputs.check_folder(args.out, names=(f"{name}_{args.method}.txt",)) / (
        f"{name}_{args.method}.txt")
    window = _open_window(f"jvtrack {name}") if args.show else None
    options = tracker_options(args)
    one_based = BOX_FORMATS[args.box_format]
    with video.LiveFrames(source) as frames:
        tracker = online.Tracker(**options)
        index, frame = frames.first
        try:
            tracker.init(frame, box)
        except ValueError as err:
            raise ValueError(f"--box {args.box}: {err}") from None
        with progress.ticking(f"tracking {name} ({args.method}): compiling"):
            warm = online.Tracker(**options)  # the same compiled step, its state thrown away
            warm.init(frame, box)
            warm.update(frame)
        stream = iter(frames)  # the reading starts here, after the compile
        tracked = 0
        with open(path, "w") as rows:
            rows.write(f"# {LIVE_COLUMNS}; {BOX_FORMAT_WORDS[args.box_format]} px\n")
            while True:
                rows.write(_live_row(index, tracker, one_based) + "\n")
                rows.flush()
                tracked += 1
                if window is not None and _show(window, frame, tracker.box):
                    break
                item = next(stream, None)
                if item is None:
                    break
                index, frame = item
                tracker.update(frame)
        print(f"tracked {tracked} of {frames.read_count} frames read ({frames.dropped} dropped "
              f"while tracking was busy); wrote {path} ({args.box_format} boxes)")
    if window is not None:
        import cv2

        cv2.destroyWindow(window)
    return 0


def _live_row(index: int, tracker, one_based: bool) -> str:
    box = np.asarray(tracker.box, np.float64) + (np.array([1.0, 1, 0, 0]) if one_based else 0)
    values = ",".join(np.format_float_positional(v, precision=4, trim="-") for v in box)
    return f"{index},{values},{tracker.score:.4f},{int(tracker.lost)}"


def _open_window(title: str) -> str:
    """A cv2 window for ``--show``; ValueError naming ``--show`` where none can be opened."""
    import os

    import cv2

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise ValueError("--show: no display (DISPLAY is not set); drop --show")
    try:
        cv2.namedWindow(title)
    except cv2.error as err:
        reason = str(err).strip().splitlines()[-1]
        raise ValueError(f"--show: OpenCV cannot open a window ({reason}); drop --show, or "
                         "install an OpenCV with GUI support") from None
    return title


def _show(window: str, frame, box) -> bool:
    """Draw ``box`` on ``frame`` in ``window``; True when q or Esc was pressed."""
    import cv2

    bgr = cv2.cvtColor(frame, cv2.COLOR_RGB2BGR)
    x, y, w, h = (int(round(float(v))) for v in box)
    cv2.rectangle(bgr, (x, y), (x + w - 1, y + h - 1), (0, 0, 255), 2)
    cv2.imshow(window, bgr)
    return (cv2.waitKey(1) & 0xFF) in QUIT_KEYS


def run_eval(args) -> int:
    """Handler of ``eval``."""
    from jvtrack import api, evaluation, evaluation_report, sequences

    if args.format == "vot" and args.box_format is not None:
        raise ValueError(f"--box-format {args.box_format}: --format vot writes VOT's 0-based "
                         "regions; drop --box-format")
    outputs.check_folder(args.out)
    options = tracker_options(args)
    seqs = sequences.find_sequences(args.dirs)
    tracker = f"jvtrack-{args.method}"
    if args.format == "jvtrack":
        names = tuple(f"{seq.name}_{args.method}.txt" for seq in seqs)
    else:
        names = sum((result_files.result_paths(args.format, tracker, seq.name) for seq in seqs),
                    result_files.shared_paths(args.format))
    out = outputs.check_folder(args.out, names=REPORT_FILES + names)
    cluster = ray_cluster(args)
    if cluster is None:
        each = (api.track_timed(sequences.load_frames(seq), seq.boxes[0], **options)
                for seq in progress.bar(seqs, desc=f"eval {args.method}", unit="sequence"))
    else:
        from jvtrack import distributed

        runs = [distributed.Run(f"{seq.name}/{args.method}/{_options_label(args)}", i, 0, 0,
                                tuple(seq.boxes[0]), "timed") for i, seq in enumerate(seqs)]
        with cluster:
            tracked = cluster.run(seqs, [options], runs, folder=out / RAY_TASKS,
                                  desc=f"eval {args.method}").tracked
        each = (api.Timed(tracked[run.key].boxes, 0.0, tracked[run.key].seconds)
                for run in runs)
    results = []
    for timed, seq in zip(each, seqs):  # each first: its bar counts the last sequence
        metrics = evaluation.sequence_metrics(timed.boxes, seq.boxes)
        results.append(evaluation_report.SequenceResult(seq.name, timed.boxes, seq.boxes, metrics,
                                             timed.fps))
    one_based = BOX_FORMATS[box_format(args)]
    if args.format == "jvtrack":
        for name, result in zip(names, results):
            sequences.write_boxes(out / name, result.boxes, one_based=one_based)
    else:
        result_files.write_results(
            out, args.format, tracker,
            [result_files.Result(seq.name, r.boxes, seq.boxes, 1.0 / max(r.fps, 1e-9),
                                 seq.frame_paths) for seq, r in zip(seqs, results)],
            one_based=one_based)
    evaluation_report.write_report(out, {args.method: results})
    print(evaluation_report.markdown_table({args.method: results}))
    written = f" ({args.format} layout under {out / tracker})" if args.format != "jvtrack" else ""
    print(f"wrote {out}{written}")
    return 0


def _options_label(args) -> str:
    """The concept tracker's --localizer and --weights as they name a Ray task's runs (a rerun
    with others is other work)."""
    return f"{args.localizer}:{args.weights}" if args.method == concept.TRACKER.name else ""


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
    options = tracker_options(args)
    seqs = sequences.find_sequences(args.dirs)
    loaded = [(seq.name, sequences.load_frames(seq), seq.boxes)
              for seq in progress.bar(seqs, desc="loading", unit="sequence")]
    frames = sum(len(boxes) for _, _, boxes in loaded)
    cluster = ray_cluster(args)
    if cluster is None:
        with progress.ticking(f"sweep: {len(settings)} settings x {len(loaded)} sequences "
                              f"({len(settings) * frames} frames), compiling and tracking"):
            result = sweeps.sweep(loaded, grid, **options)
    else:
        with cluster:
            result = sweeps.sweep(loaded, grid, **options, cluster=cluster,
                                  folder=out / RAY_TASKS)
    paths = sweeps.write_sweep(result, out)
    print(sweeps.markdown_table(result))
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0
