"""Peak resident memory of tracking a video as a stream, for a short and a long sequence.

    python benchmarks/long_sequence_memory.py [--lengths 300 3000] [--methods color vote concept]
        [--size 320x240] [--loaded color] [--cli color]

The synthetic sequence (``jvtrack.synthetic``, 300 frames) is played forwards and backwards to
each length and written as an MP4 video (``mp4v``). Each (method, length) runs in a fresh
process: ``jvtrack.track(sequences.iter_frames(seq), ...)`` on the video, the frames decoded in
a background thread and tracked in chunks (``jvtrack.api.CHUNK`` frames at most), and the
process's peak resident set (``resource.getrusage(...).ru_maxrss``, compile included) is read at
the end. Memory bounded by the chunk shows as the same peak for every length. Beside them, for
the ``--loaded`` methods, the same video decoded whole first (``sequences.load_frames``, the
frames of ``jvtrack eval``), which grows with the length: the measurement sees a sequence held in
memory. For the ``--cli`` methods, ``jvtrack track VIDEO --box ...`` as a user runs it (boxes and
the annotated video written). Prints a table of peaks (MiB) and the growth from the shortest to
the longest length.
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jvtrack import synthetic  # noqa: E402

BASE_FRAMES = 300  # frames of the synthetic sequence, replayed to each length


def write_video(path: Path, length: int, width: int, height: int) -> list[float]:
    """Write ``length`` frames of the synthetic sequence (forwards and backwards) to ``path``;
    returns the first box."""
    seq = synthetic.make_sequence(num_frames=BASE_FRAMES, height=height, width=width)
    order = np.resize(np.r_[np.arange(BASE_FRAMES), np.arange(BASE_FRAMES - 2, 0, -1)], length)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 25, (width, height))
    if not writer.isOpened():
        raise OSError(f"{path}: cannot open a video writer")
    try:
        for i in order:
            writer.write(cv2.cvtColor(seq.frames[i], cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
    return seq.boxes[0].tolist()


WAYS = {"streamed": "streamed (`iter_frames`)", "loaded": "decoded whole (`load_frames`)",
        "cli": "`jvtrack track` (boxes and video)"}


def child(video: str, box: list[float], method: str, way: str) -> dict:
    """Track ``video`` in this process one of the :data:`WAYS`; the frames tracked, seconds and
    peak RSS (MiB)."""
    import jvtrack
    from jvtrack import cli, sequences

    start = time.perf_counter()
    if way == "cli":
        with tempfile.TemporaryDirectory() as out:
            status = cli.main(argv=["track", video, "--box", ",".join(map(str, box)),
                                    "--box-format", "zero", "--method", method, "--out", out])
            if status:
                raise RuntimeError(f"jvtrack track exited with {status}")
            count = len(np.loadtxt(next(Path(out).glob("*.txt")), delimiter=",", ndmin=2))
    else:
        seq = sequences.load_sequence(video, box=box)
        frames = sequences.load_frames(seq) if way == "loaded" else sequences.iter_frames(seq)
        count = len(jvtrack.track(frames, box, method=method))
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    return {"frames": count, "seconds": seconds, "peak_mib": peak}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lengths", type=int, nargs="+", default=[300, 3000])
    parser.add_argument("--methods", nargs="*", default=["color", "vote", "concept"],
                        help="methods run on the video as a stream")
    parser.add_argument("--loaded", nargs="*", default=["color"],
                        help="methods also run on the video decoded whole first")
    parser.add_argument("--cli", nargs="*", default=["color"],
                        help="methods also run as `jvtrack track VIDEO --box ...`")
    parser.add_argument("--size", default="320x240", help="frame WIDTHxHEIGHT")
    parser.add_argument("--child", nargs=4, metavar=("VIDEO", "BOX", "METHOD", "WAY"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        video, box, method, way = args.child
        print(json.dumps(child(video, json.loads(box), method, way)))
        return 0
    width, height = (int(v) for v in args.size.split("x"))
    runs = ([(m, "streamed") for m in args.methods] + [(m, "loaded") for m in args.loaded]
            + [(m, "cli") for m in args.cli])
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for length in args.lengths:
            video = Path(tmp) / f"synthetic_{length}.mp4"
            box = write_video(video, length, width, height)
            print(f"{video.name}: {length} frames of {width} x {height}, "
                  f"{video.stat().st_size / 2**20:.1f} MiB", flush=True)
            for method, way in runs:
                run = subprocess.run(
                    [sys.executable, __file__, "--child", str(video), json.dumps(box), method,
                     way], capture_output=True, text=True)
                if run.returncode:
                    raise RuntimeError(f"{method} {way}: {run.stderr[-2000:]}")
                result = json.loads(run.stdout.splitlines()[-1])
                if result["frames"] != length:
                    raise RuntimeError(f"{method}: tracked {result['frames']} of {length} frames")
                rows[method, way, length] = result["peak_mib"]
                print(f"  {method:8s} {way:9s} peak {result['peak_mib']:7.1f} MiB, "
                      f"{result['seconds']:6.1f} s (compile included)", flush=True)
    lengths = args.lengths
    print("\npeak resident memory (MiB)")
    print("| method | how | " + " | ".join(f"{n} frames" for n in lengths)
          + f" | {lengths[-1]} - {lengths[0]} |")
    print("|---|---|" + "---:|" * (len(lengths) + 1))
    for method, way in runs:
        peaks = [rows[method, way, n] for n in lengths]
        print(f"| {method} | {WAYS[way]} | " + " | ".join(f"{p:.0f}" for p in peaks)
              + f" | {peaks[-1] - peaks[0]:+.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
