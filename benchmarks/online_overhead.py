"""jvtrack.Tracker's per-call overhead: a frame through ``update`` beside a frame of
``jvtrack.track`` on in-memory frames, same method, frames and settings, one run.

    python benchmarks/online_overhead.py [SEQUENCE_DIR] [--methods vote color] [--repeats 3]

SEQUENCE_DIR defaults to the shared data's tracking/Crossing. For each method: both compiled
first (not timed), then ``repeats`` alternating timed runs of each; prints the median
per-frame time of ``track`` (the whole array in one compiled call) and of the ``update`` loop
(one compiled call per frame, the frame copied in and the output copied out each time), their
ratio, and whether the boxes are identical.
"""

import argparse
import time

import numpy as np

import jvtrack
from jvtrack import sequences, shared_data


def _online_boxes(tracker, frames, box):
    tracker.init(frames[0], box)
    return np.stack([tracker.box] + [tracker.update(frame)[1] for frame in frames[1:]])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sequence", nargs="?", default=None)
    parser.add_argument("--methods", nargs="+", default=["vote", "color"])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    folder = args.sequence or shared_data.path("tracking", "Crossing")
    seq = sequences.load_sequence(folder)
    frames, box = sequences.load_frames(seq), seq.boxes[0]
    print(f"{seq.name}: {len(frames)} frames of {frames.shape[2]}x{frames.shape[1]}, frames in "
          f"memory, {args.repeats} timed runs each")
    for method in args.methods:
        tracker = jvtrack.Tracker(method=method)
        expected = jvtrack.track(frames, box, method=method)  # compiles
        same = np.array_equal(_online_boxes(tracker, frames, box), expected)  # compiles
        track_s, online_s = [], []
        for _ in range(args.repeats):
            start = time.perf_counter()
            jvtrack.track(frames, box, method=method)
            track_s.append(time.perf_counter() - start)
            start = time.perf_counter()
            _online_boxes(tracker, frames, box)
            online_s.append(time.perf_counter() - start)
        per_frame = [float(np.median(s)) / (len(frames) - 1) for s in (track_s, online_s)]
        print(f"  {method}: track {per_frame[0] * 1e3:.3f} ms/frame, Tracker.update "
              f"{per_frame[1] * 1e3:.3f} ms/frame, ratio {per_frame[1] / per_frame[0]:.3f} "
              f"(overhead {(per_frame[1] - per_frame[0]) * 1e6:.0f} us/frame); boxes identical: "
              f"{same}")


if __name__ == "__main__":
    main()
