"""OpenCV's classic trackers on annotated sequences, evaluated with jvtrack's OTB protocol.

A module (importable as ``benchmarks.opencv_trackers`` from the repo root, or as
``opencv_trackers`` from a script in ``benchmarks/``) and a script::

    python benchmarks/opencv_trackers.py --sequences ../shared/data/tracking \
        [--methods CSRT KCF] [--out DIR]

From another benchmark: ``runs = run_opencv(sequences, frames=frames)`` then
``results = to_results(runs, sequences)``, add jvtrack's own ``{method: [SequenceResult]}``
entries to ``results`` and pass it to :func:`jvtrack.evaluation_report.write_report` or
:func:`format_table`.

Timing: tracking only (``init`` plus every ``update``), frames already decoded in memory and
converted to BGR before the clock starts, one OpenCV thread (``cv2.setNumThreads(1)``). FPS of a
sequence = frames / seconds; the aggregate FPS of a method = all frames / all seconds.

Boxes: the trackers are initialized with the first ground-truth box; the new-style trackers
(CSRT, KCF, MIL) take an integer ``cv2.Rect``, so that box is rounded to whole pixels; the legacy
ones (MOSSE, MedianFlow) take it as floats. A frame whose ``update`` reports failure gets a NaN
row, which the OTB protocol replaces by the previous result.

As a cross-check of jvtrack.evaluation and jvtrack.sequences this reproduces the mean AUCs
measured with OpenCV's own tools when the project began (the project's design notes: CSRT 0.554,
KCF 0.149, MOSSE 0.088, MedianFlow 0.287), and the check is
sensitive to the conventions: from the same MedianFlow boxes, IoU >= t instead of > t gives 0.309
and a trapezoid AUC 0.288; reading OTB files as 0-based gives 0.306, VOT as 1-based 0.292.

MIL draws its samples from a random generator inside OpenCV that lives as long as the process
and is not reset by ``cv2.setRNGSeed``: its result on a sequence depends on how many MIL runs came
before it in the same process (here Crossing + Football1 gave AUC 0.187/0.351, 0.529/0.454,
0.597/0.616 in three successive runs). A fresh process running the sequences in the same order
repeats its numbers.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from collections.abc import Sequence as Seq
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np

from jvtrack.evaluation import sequence_metrics
from jvtrack.evaluation_report import SequenceResult, summary, write_report
from jvtrack.sequences import find_sequences, load_frames

# name -> (constructor's attribute path in cv2, takes an integer Rect)
OPENCV_TRACKERS: dict[str, tuple[str, bool]] = {
    "CSRT": ("TrackerCSRT_create", True),
    "KCF": ("TrackerKCF_create", True),
    "MIL": ("TrackerMIL_create", True),
    "MOSSE": ("legacy.TrackerMOSSE_create", False),
    "MedianFlow": ("legacy.TrackerMedianFlow_create", False),
}
OPENCV_METHODS = tuple(OPENCV_TRACKERS)
CONTRIB_HINT = (
    "OpenCV's classic trackers come with opencv-contrib-python-headless, which jvtrack "
    "does not install (it writes the same cv2 package as opencv-python-headless). "
    "Swap them for the benchmarks: pip uninstall -y opencv-python-headless && "
    "pip install opencv-contrib-python-headless"
)


def opencv_constructor(method: str) -> Callable:
    """The cv2 constructor of ``method``; SystemExit with :data:`CONTRIB_HINT` when this cv2
    build lacks it (plain opencv-python-headless has no CSRT, KCF, MOSSE or MedianFlow)."""
    obj = cv2
    for part in OPENCV_TRACKERS[method][0].split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise SystemExit(f"cv2 {cv2.__version__} has no {method} tracker. {CONTRIB_HINT}")
    return obj


class TrackRun(NamedTuple):
    """One method on one sequence."""

    method: str
    sequence: str
    boxes: np.ndarray  # (T, 4) float64 predicted [x, y, w, h], 0-based px; NaN where it failed
    seconds: float  # tracking-only wall time (init + updates)
    fps: float  # frames / seconds


def track_opencv(method: str, frames_bgr: Seq[np.ndarray], box) -> tuple[np.ndarray, float]:
    """Run one OpenCV tracker over frames in memory.

    Args:
      method: one of :data:`OPENCV_METHODS`.
      frames_bgr: T frames (H, W, 3) uint8 BGR.
      box: (4,) first box ``[x, y, w, h]``, 0-based px.
    Returns:
      ``(boxes, seconds)``: (T, 4) float64 predicted boxes (row 0 is the given box, NaN where
      ``update`` failed) and the tracking-only wall time in seconds.
    """
    if method not in OPENCV_TRACKERS:
        raise ValueError(
            f"unknown OpenCV tracker {method!r}; choose one of {', '.join(OPENCV_METHODS)}"
        )
    create, integer_rect = opencv_constructor(method), OPENCV_TRACKERS[method][1]
    box = np.asarray(box, np.float64)
    init_box = tuple(int(round(v)) for v in box) if integer_rect else tuple(float(v) for v in box)
    out = np.full((len(frames_bgr), 4), np.nan)
    out[0] = box
    tracker = create()
    start = time.perf_counter()
    tracker.init(frames_bgr[0], init_box)
    for t in range(1, len(frames_bgr)):
        ok, found = tracker.update(frames_bgr[t])
        if ok:
            out[t] = found
    return out, time.perf_counter() - start


def run_opencv(
    sequences, *, methods: Seq[str] = OPENCV_METHODS, frames=None, progress=None, repeats: int = 1
) -> dict[str, list[TrackRun]]:
    """Run OpenCV trackers on sequences, single-threaded.

    Args:
      sequences: list of :class:`jvtrack.sequences.Sequence` (the first ground-truth box
        initializes each tracker).
      methods: names from :data:`OPENCV_METHODS`.
      frames: optional list of (T, H, W, 3) uint8 RGB arrays, one per sequence, already in
        memory (the lead's benchmark passes the frames it loaded); decoded here otherwise.
      progress: optional callable ``progress(method, sequence_name)`` called before each run.
      repeats: runs per tracker and sequence; the boxes are the first run's, the time the
        median (as :func:`jvtrack.api.track_timed`'s).
    Returns:
      ``{method: [TrackRun per sequence]}``.
    """
    for method in methods:  # before any work: say what to install when a tracker is missing
        opencv_constructor(method)
    cv2.setNumThreads(1)
    if frames is None:
        frames = [load_frames(seq) for seq in sequences]
    bgr = [[cv2.cvtColor(f, cv2.COLOR_RGB2BGR) for f in fs] for fs in frames]
    runs: dict[str, list[TrackRun]] = {}
    for method in methods:
        runs[method] = []
        for seq, seq_bgr in zip(sequences, bgr):
            if progress is not None:
                progress(method, seq.name)
            boxes, seconds = track_opencv(method, seq_bgr, seq.boxes[0])
            seconds = float(
                np.median(
                    [seconds]
                    + [track_opencv(method, seq_bgr, seq.boxes[0])[1] for _ in range(repeats - 1)]
                )
            )
            runs[method].append(TrackRun(method, seq.name, boxes, seconds, len(seq_bgr) / seconds))
    return runs


def to_results(runs: dict[str, list[TrackRun]], sequences) -> dict[str, list[SequenceResult]]:
    """Evaluate runs against the sequences' ground truth, in the form
    :mod:`jvtrack.evaluation_report` takes (``{method: [SequenceResult]}``), so jvtrack's own runs
    can be added beside them."""
    gts = {seq.name: seq.boxes for seq in sequences}
    return {
        method: [
            SequenceResult(
                r.sequence,
                r.boxes,
                gts[r.sequence],
                sequence_metrics(r.boxes, gts[r.sequence]),
                r.fps,
            )
            for r in method_runs
        ]
        for method, method_runs in runs.items()
    }


def format_table(results: dict[str, list[SequenceResult]]) -> str:
    """A plain-text table: per method mean AUC, precision@20, mean CLE, VOC and aggregate FPS
    (all frames / all seconds), then the AUC of each sequence."""
    table = summary(results)
    names = list(next(iter(table.values()))["sequences"])
    head = f"{'method':<11}{'AUC':>7}{'P@20':>7}{'CLE':>8}{'VOC':>7}{'FPS':>9}  " + "".join(
        f"{n[:10]:>11}" for n in names
    )
    lines = [head, "-" * len(head)]
    for method, row in table.items():
        m = row["mean"]
        per = "".join(f"{row['sequences'][n]['auc']:>11.3f}" for n in names)
        lines.append(
            f"{method:<11}{m['auc']:>7.3f}{m['precision20']:>7.3f}{m['mean_cle']:>8.1f}"
            f"{m['voc']:>7.3f}{m['fps']:>9.1f}  {per}"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    default = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "tracking"
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--sequences",
        nargs="+",
        default=[str(default)],
        metavar="DIR",
        help="sequence folders or folders of them (default: ../shared/data/tracking)",
    )
    parser.add_argument(
        "--methods", nargs="+", default=list(OPENCV_METHODS), choices=OPENCV_METHODS
    )
    parser.add_argument(
        "--out", metavar="DIR", help="also write plots and tables (jvtrack.evaluation_report) here"
    )
    args = parser.parse_args(argv)
    sequences = find_sequences(args.sequences)
    print(
        f"{len(sequences)} sequences, {sum(s.num_frames for s in sequences)} frames",
        file=sys.stderr,
    )
    runs = run_opencv(
        sequences,
        methods=args.methods,
        progress=lambda m, s: print(f"  {m} on {s}", file=sys.stderr),
    )
    results = to_results(runs, sequences)
    print(format_table(results))
    if args.out:
        files = write_report(args.out, results, title="OpenCV trackers")
        print(f"report: {', '.join(str(f) for f in files)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
