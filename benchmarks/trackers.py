"""jvtrack's trackers beside OpenCV's, on the same sequences, in one run.

    python benchmarks/trackers.py [--sequences DIR...] [--methods color vote] \
        [--opencv CSRT KCF ...] [--repeats N] [--rounds R] [--out DIR] [--json FILE]

Prints, per method, mean AUC, precision@20 and tracking-only FPS (frames in memory, after
compilation, the median of N timed runs per sequence, for OpenCV's trackers too; compile time
reported apart), the speed ratios to each OpenCV tracker measured in this run, the aggregate FPS
of tracking all sequences at once (``jvtrack.track_many``, in threads on all cores, and one
vmapped ``driver.track_batch``) against a loop of ``jvtrack.track`` over them, in R rounds of
the three (benchmarks/throughput.py: each ratio within a round, the median printed), and
end-to-end FPS from the JPEG folder against decode-only on the sequence of largest frames.
``--json FILE`` writes the same numbers with the run's context (``run_record``): the source of
the docs' results page.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_record  # noqa: E402
import throughput  # noqa: E402
from opencv_trackers import OPENCV_METHODS, format_table, run_opencv, to_results  # noqa: E402

from jvtrack import api, evaluation, evaluation_report, sequences  # noqa: E402
from jvtrack.trackers import METHODS  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "tracking"


def run_jvtrack(method, seqs, frames, repeats):
    """Per sequence: (SequenceResult, compile seconds)."""
    results, compile_s = [], []
    for seq, f in zip(seqs, frames):
        timed = api.track_timed(f, seq.boxes[0], method=method, repeats=repeats)
        metrics = evaluation.sequence_metrics(timed.boxes, seq.boxes)
        results.append(evaluation_report.SequenceResult(seq.name, timed.boxes, seq.boxes, metrics,
                                                        timed.fps))
        compile_s.append(timed.compile_s)
        print(
            f"  {method} on {seq.name}: AUC {float(metrics.auc):.3f}, {timed.fps:.0f} FPS, "
            f"compile {timed.compile_s:.1f} s",
            file=sys.stderr,
        )
    return results, compile_s


def end_to_end(method, seq):
    """(decode-only FPS, end-to-end FPS) streaming the sequence from its files (decoding in
    threads, tracking in compiled chunks)."""
    api.track(sequences.iter_frames(seq), seq.boxes[0], method=method)  # compile the chunk path
    start = time.perf_counter()
    n = sum(1 for _ in sequences.iter_frames(seq))
    decode = n / (time.perf_counter() - start)
    start = time.perf_counter()
    api.track(sequences.iter_frames(seq), seq.boxes[0], method=method)
    return decode, n / (time.perf_counter() - start)


def _fps_list(values) -> str:
    return " / ".join(f"{v:.0f}" for v in values)


def _without_curves(row: dict) -> dict:
    """A summary row without its success and precision curves (the scores stay)."""
    return {k: v for k, v in row.items() if k not in ("success", "precision")}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequences", nargs="+", default=[str(DATA)], metavar="DIR")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--opencv", nargs="*", default=list(OPENCV_METHODS), choices=OPENCV_METHODS)
    parser.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="timed runs per tracker and sequence, the median reported (default 3)",
    )
    parser.add_argument("--rounds", type=int, default=3,
                        help="rounds of one by one, track_many and vmapped (default 3)")
    parser.add_argument("--out", metavar="DIR", help="also write plots and tables here")
    parser.add_argument("--json", metavar="FILE", help="also write the numbers and the run here")
    args = parser.parse_args(argv)
    run = run_record.start()

    seqs = sequences.find_sequences(args.sequences)
    frames = [sequences.load_frames(s) for s in seqs]
    print(f"{len(seqs)} sequences, {sum(len(f) for f in frames)} frames", file=sys.stderr)
    results, compile_s = {}, {}
    for method in args.methods:
        results[method], compile_s[method] = run_jvtrack(method, seqs, frames, args.repeats)
    if args.opencv:
        runs = run_opencv(
            seqs,
            methods=args.opencv,
            frames=frames,
            repeats=args.repeats,
            progress=lambda m, s: print(f"  {m} on {s}", file=sys.stderr),
        )
        results.update(to_results(runs, seqs))

    print(format_table(results))
    table = evaluation_report.summary(results)
    fps = {m: row["mean"]["fps"] for m, row in table.items()}
    largest = max(range(len(seqs)), key=lambda i: frames[i][0].size)  # decoding costs most here
    print()
    at_once = {}
    for method in args.methods:
        seq_fps = [r.fps for r in results[method]]
        ratios = ", ".join(f"{fps[method] / fps[o]:.1f}x {o}" for o in args.opencv)
        print(
            f"{method}: tracking-only {fps[method]:.0f} FPS aggregate "
            f"(per sequence {min(seq_fps):.0f}-{max(seq_fps):.0f}); {ratios}"
        )
        print(f"{method}: compile {max(compile_s[method]):.1f} s at most per new shape")
        many = throughput.interleaved(method, seqs, frames, rounds=args.rounds)
        print(
            f"{method}: a loop of track over the {len(seqs)} sequences "
            f"{_fps_list(many['one_by_one_fps'])} FPS in {args.rounds} rounds; in each round "
            f"then track_many in {many['track_many_threads']} threads "
            f"{_fps_list(many['track_many_fps'])} FPS, median "
            f"{many['track_many_ratio']:.2f}x the round's loop"
        )
        print(
            f"{method}: one vmapped batch of {len(seqs)} sequences (padded to "
            f"{max(len(f) for f in frames)} frames each) {_fps_list(many['vmapped_fps'])} FPS, "
            f"median {many['vmapped_ratio']:.2f}x the round's loop"
        )
        decode, e2e = end_to_end(method, seqs[largest])
        track_fps = results[method][largest].fps
        serial = 1.0 / (1.0 / decode + 1.0 / track_fps)  # both stages sharing the same cores
        print(
            f"{method}: {seqs[largest].name} from files: decode-only {decode:.0f} FPS, "
            f"tracking-only "
            f"{track_fps:.0f} FPS, end-to-end {e2e:.0f} FPS = {e2e / decode:.0%} of decode-only, "
            f"{e2e / serial:.0%} of 1 / (1/decode + 1/track)"
        )
        at_once[method] = {
            "compile_s_max": max(compile_s[method]), **many,
            "stream": {"sequence": seqs[largest].name, "decode_fps": decode,
                       "track_fps": track_fps, "end_to_end_fps": e2e},
        }
    if args.json:
        rows = {m: {"mean": _without_curves(row["mean"]),
                    "sequences": {n: _without_curves(r) for n, r in row["sequences"].items()}}
                for m, row in table.items()}
        run["repeats"] = args.repeats
        run_record.write(args.json, run, {"methods": rows, "throughput": at_once})
    if args.out:
        evaluation_report.write_report(args.out, results, title="jvtrack vs OpenCV")
    return 0


if __name__ == "__main__":
    sys.exit(main())
