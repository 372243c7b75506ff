"""Stereo tracking end to end from two video files, beside the same pairs in memory.

    python benchmarks/stereo_video.py [--pairs 240] [--repeats 3] [--codec MJPG] [--json FILE]

The simulator's tracing path at 1280 x 720 (with its hidden-LED events), written as two video
files (``--codec``: a cv2 fourcc in .avi; MJPG, what USB cameras deliver, by default), then
tracked, in one process, each row the median of ``--repeats`` timed runs, the rows
interleaved so that a change of the machine's load reaches all of them:

- in memory, scan: ``pipeline.track_sequence`` (what ``stereo demo`` times);
- in memory, per pair: ``track.run`` over the frames (``stereo track``'s loop);
- decode only: ``sources.StereoSource`` over the two files, no tracking;
- end to end: ``StereoSource`` -> ``track.run`` (a decoding thread per camera, tracking in
  the main thread: what ``stereo track --left L --right R`` does);
- the peer, sequential: each pair read with ``cv2.VideoCapture.read`` in the tracking thread,
  then tracked (no overlap).

Each row also gives the CPU time per pair of the whole process (``time.process_time``, every
thread): on a loaded machine the rates fall with the CPU share the process gets, the CPU
time much less so.

Issue 32's targets: end to end at least 100 pairs/s, in memory at least 200 pairs/s.
"""
import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2

from jvtrack.stereo import pipeline, simulate, sources, table, track

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_record  # noqa: E402

TARGET_VIDEO, TARGET_MEMORY = 100.0, 200.0  # pairs/s


def sequential_pairs(paths):
    """The peer: both videos read in the consumer's thread, one pair at a time."""
    caps = [cv2.VideoCapture(str(p)) for p in paths]
    try:
        while True:
            frames = []
            for cap in caps:
                ok, bgr = cap.read()
                if not ok:
                    return
                frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
            yield frames[0], frames[1]
    finally:
        for cap in caps:
            cap.release()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=240)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--codec", default="MJPG", help="cv2 fourcc of the videos (MJPG)")
    ap.add_argument("--json", metavar="FILE", help="also write the numbers and the run here")
    args = ap.parse_args()
    context = run_record.start()
    scene = simulate.default_scene()
    renderer = simulate.Renderer(scene, seed=0)
    reg = table.register(scene.rig, *renderer.registration_pair(), layout=scene.layout)
    rot, tip, _ = simulate.tracing_path(n=args.pairs)
    hidden = simulate.default_hidden(args.pairs)
    lefts, rights = renderer.sequence(rot, tip, hidden)
    geom = pipeline.make_geometry(scene.rig, T_table_left=reg.T_table_left,
                                  tip_offset=scene.holder.tip_offset)
    n = args.pairs
    with tempfile.TemporaryDirectory() as tmp:
        paths = [Path(tmp) / f"{side}.avi" for side in sources.SIDES]
        for path, frames in zip(paths, (lefts, rights)):
            sources.write_video(path, frames, fourcc=args.codec)
        mb = sum(p.stat().st_size for p in paths) / 2**20

        def from_files():
            src = sources.StereoSource(*map(str, paths))
            try:
                return track.run(src, geom)
            finally:
                src.close()

        def decode_only():
            src = sources.StereoSource(*map(str, paths))
            try:
                return sum(1 for _ in src)
            finally:
                src.close()

        rows = {
            "in memory, scan (pipeline.track_sequence)":
                lambda: pipeline.track_sequence(lefts, rights, geom).ok,
            "in memory, per pair (track.run)": lambda: track.run(zip(lefts, rights), geom),
            "decode only (StereoSource)": decode_only,
            "end to end: StereoSource -> track.run": from_files,
            "peer: sequential cv2 read -> track.run":
                lambda: track.run(sequential_pairs(paths), geom),
        }
        t0 = time.perf_counter()
        for fn in rows.values():  # compile and warm the caches
            fn()
        warm_s = time.perf_counter() - t0
        times = {name: [] for name in rows}
        cpu = {name: [] for name in rows}
        counts = {}
        for _ in range(args.repeats):
            for name, fn in rows.items():
                t0, c0 = time.perf_counter(), time.process_time()
                out = fn()
                times[name].append(time.perf_counter() - t0)
                cpu[name].append(time.process_time() - c0)
                counts[name] = out if isinstance(out, int) else len(out)
    pps = {name: counts[name] / statistics.median(t) for name, t in times.items()}
    cpu_ms = {name: 1e3 * statistics.median(c) / counts[name] for name, c in cpu.items()}
    print(f"{n} pairs of 1280x720, two {args.codec} files ({mb:.0f} MiB); median of "
          f"{args.repeats} interleaved runs (warm-up {warm_s:.0f} s)")
    print("| input | pairs | pairs/s | CPU ms per pair (all threads) |")
    print("|---|---:|---:|---:|")
    for name, v in pps.items():
        print(f"| {name} | {counts[name]} | {v:.1f} | {cpu_ms[name]:.2f} |")
    e2e = pps["end to end: StereoSource -> track.run"]
    memory = pps["in memory, scan (pipeline.track_sequence)"]
    per_pair = pps["in memory, per pair (track.run)"]
    peer = pps["peer: sequential cv2 read -> track.run"]
    print(f"end to end / sequential peer: {e2e / peer:.2f}x; end to end / in memory per pair: "
          f"{e2e / per_pair:.2f}")
    print(f"targets: end to end >= {TARGET_VIDEO:g} pairs/s: "
          f"{'met' if e2e >= TARGET_VIDEO else 'NOT met'} ({e2e:.1f}); in memory >= "
          f"{TARGET_MEMORY:g} pairs/s: {'met' if memory >= TARGET_MEMORY else 'NOT met'} "
          f"({memory:.1f} scan, {per_pair:.1f} per pair)")
    if args.json:
        run_record.write(args.json, context, {
            "pairs": n, "codec": args.codec, "video_mib": mb, "repeats": args.repeats,
            "pairs_per_s": pps, "cpu_ms_per_pair": cpu_ms,
            "end_to_end_over_sequential": e2e / peer})


if __name__ == "__main__":
    main()
