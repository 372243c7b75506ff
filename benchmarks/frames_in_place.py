"""`jvtrack.track` on ordinary numpy arrays against the same frames 64-byte aligned, in one run.

    python benchmarks/frames_in_place.py [--sequence DIR] [--frames 240] [--repeats 5]
        [--methods color vote]

An aligned array (``sequences.load_frames``) is read in place by XLA. An unaligned one (here the
same frames 16 bytes off alignment, as ``np.stack`` of decoded frames may give) is read in place
too, in chunks, each a byte view from the 64-byte boundary at or before its first frame
(``driver.track_chunk_bytes``). One that is not contiguous (here every row one pixel wider than
the frame) is copied into aligned chunks while the previous chunk is tracked. Beside them, the
unaligned array handed to ``jax.device_put`` whole, which copies it before tracking starts.
The sequence's frames (default uav123_boat1 of ``../shared/data/train``, 1280 x 720) are
repeated forwards and backwards to ``--frames`` frames. Prints, per method, the tracking-only
FPS of each (the median of ``--repeats`` timed calls, the four alternated), their ratios to the
aligned array's, and whether the boxes are identical.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jvtrack  # noqa: E402
from jvtrack import api, sequences  # noqa: E402
from jvtrack.trackers import driver  # noqa: E402

DATA = ROOT / ".." / "shared" / "data" / "train" / "uav123_boat1"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequence", default=str(DATA))
    parser.add_argument("--frames", type=int, default=240)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--methods", nargs="+", default=["color", "vote"])
    args = parser.parse_args()
    seq = sequences.load_sequence(args.sequence)
    loaded = sequences.load_frames(seq)
    order = np.resize(np.r_[np.arange(len(loaded)), np.arange(len(loaded) - 2, 0, -1)],
                      args.frames)
    aligned = sequences.empty_frames((args.frames, *loaded.shape[1:]))
    aligned[...] = loaded[order]
    ordinary = sequences.empty_frames((aligned.size + 16,))[16:].reshape(aligned.shape)
    ordinary[...] = aligned  # 16 bytes past a 64-byte boundary
    t, h, w, _ = aligned.shape
    strided = np.empty((t, h, w + 1, 3), np.uint8)[:, :, :w]
    strided[...] = aligned
    assert api.in_place(aligned) and not api.in_place(ordinary) and not api.in_place(strided)
    box = seq.boxes[0]
    hw = jnp.asarray((h, w), jnp.int32)
    print(f"{seq.name}: {args.frames} frames of {w} x {h}, median of {args.repeats} calls")
    for method in args.methods:
        tracker, options = api.tracker_options(method, None, None, None)

        def copied_whole(frames=ordinary, tracker=tracker, options=options):
            outs = driver.track_sequence(tracker, jax.device_put(frames), box,
                                         jnp.int32(len(frames)), hw, **options)
            return np.concatenate([np.asarray(box, np.float32)[None], np.asarray(outs.box)])

        variants = {"aligned": lambda m=method: jvtrack.track(aligned, box, method=m),
                    "unaligned": lambda m=method: jvtrack.track(ordinary, box, method=m),
                    "not contiguous": lambda m=method: jvtrack.track(strided, box, method=m),
                    "unaligned, copied whole": copied_whole}
        boxes = {name: run() for name, run in variants.items()}  # compile
        times = {name: [] for name in variants}
        for _ in range(args.repeats):
            for name, run in variants.items():
                start = time.perf_counter()
                run()
                times[name].append(time.perf_counter() - start)
        fps = {k: (args.frames - 1) / float(np.median(v)) for k, v in times.items()}
        parts = [f"{k} {v:.0f} FPS ({v / fps['aligned']:.2f}x)" for k, v in fps.items()]
        same = all(np.array_equal(boxes["aligned"], b) for b in boxes.values())
        print(f"{method}: {', '.join(parts)}; boxes identical: {same}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
