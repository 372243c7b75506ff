"""The vote tracker's variants side by side in one run: OPE on every sequence, frames padded to
one size so that each variant compiles once.

    python benchmarks/vote_same_run.py [--part tuning|checking|all] [--names NAME...] \
        [--gray add|only] [--variant NAME[:KEY=VALUE,...]]... [--pad H W] [--json FILE]
    python benchmarks/vote_same_run.py --speed NAME [--variant ...]... [--repeats N]
    python benchmarks/vote_same_run.py --summary FILE

Default: the 28 shared sequences (``../shared/data/tracking`` and ``../shared/data/train``),
variants ``default`` (the current defaults) and those given (benchmarks/tracker_variants.py's
``NAME:KEY=VALUE,...``, the keys of :class:`~jvtrack.trackers.vote.VoteConfig` or
``VoteParams``). benchmarks/robustness.py compiles each method once per frame size (28
sequences, about ten sizes); here every frame is zero-padded to ``--pad`` (default 720 x 1280,
the largest shared frame) and tracked with its real size as ``image_hw`` (the trackers' contract:
samples outside it replicate the real image's edge, so the logic is that of the unpadded
frames; the compiled program is not, and the chaotic tracker's boxes can differ: vot15_bag's
OPE is 0.517 at 720 x 1280 and 0.740 unpadded or at 736 x 1296, record 37), in chunks of
:data:`jvtrack.api.CHUNK` frames through
:func:`jvtrack.trackers.driver.track_chunk`, so a variant compiles once for all sequences. One
OPE run per sequence, scored by :func:`jvtrack.robustness.evaluate` (absent-target rows left
out). Prints one line per sequence (OPE AUC and the frames reported lost), then
benchmarks/robustness.py's tables (parts, groups, the lowest five) and, per variant, how many of
the frames without a target (NaN ground-truth rows) and with one it reported lost; ``--json``
writes robustness.py's format, which ``robustness.py --merge`` reads. ``--speed NAME`` tracks
nothing else: it times each variant on that sequence's frames in memory
(:func:`jvtrack.api.track_timed`, unpadded, tracking only), the variants alternating, ``--repeats``
rounds, and prints each variant's median FPS and its ratio to the first. ``--summary FILE``
tracks nothing: it reads a ``--json`` file and prints, per variant beside the first, the mean
OPE AUC over the 19 sequences shared before issue 30 (the 28 less :data:`ADDED`), over each part
of the originals and of the gray versions, and over the people, small-target and occlusion
groups, with the sequences up and down by more than ``UP_DOWN`` in each part.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import robustness as tables  # noqa: E402  (benchmarks/robustness.py)
import run_record  # noqa: E402
import tracker_variants  # noqa: E402
from development_split import PARTS  # noqa: E402
from sequence_groups import attribute_groups, mean_saturation  # noqa: E402

from jvtrack import api, robustness, sequences, shared_data  # noqa: E402
from jvtrack.trackers import driver, vote  # noqa: E402

# the 9 sequences issue 30 added to ../shared/data/train; the other 19 were shared before
ADDED = ("tld_pedestrian2", "uav123_group3_2", "uav123_truck4_1", "uav123_group2_2",
         "uav123_person12_1", "uav123_bike1", "uav123_car14", "uavdt_S1301", "uavdt_S1606")
SUMMARY_GROUPS = ("people", "small target", "occlusion")
UP_DOWN = 0.02  # an AUC change larger than this counts a sequence up or down


def summary(path: str) -> int:
    """Print the ``--summary`` tables of a ``--json`` file (the module docstring)."""
    per = json.loads(Path(path).read_text())["results"]["sequences"]
    methods = [k for k in next(iter(per.values())) if k.startswith("vote")]
    auc = {m: {n: r[m]["OPE"]["auc"] for n, r in per.items()} for m in methods}
    gray = {n for n in per if n.endswith(sequences.GRAY_SUFFIX)}
    sets = {"19 before": [n for n in per if n not in gray and n not in ADDED]}
    for kind, members in (("originals", [n for n in per if n not in gray]),
                          ("gray", sorted(gray))):
        for part in PARTS:
            sets[f"{kind} {part}"] = [n for n in members if per[n]["part"] == part]
    for g in SUMMARY_GROUPS:
        sets[f"{g} (both)"] = [n for n in per if g in per[n]["groups"]]
    print("mean OPE AUC (n sequences); up / down: sequences beside the first variant by more "
          f"than {UP_DOWN}")
    print(f"{'set':26s}" + "".join(f"{m:<22s}" for m in methods))
    first = methods[0]
    for name, members in sets.items():
        row = f"{name + f' ({len(members)})':26s}"
        for m in methods:
            mean = np.mean([auc[m][n] for n in members]) if members else float("nan")
            up = sum(auc[m][n] > auc[first][n] + UP_DOWN for n in members)
            down = sum(auc[m][n] < auc[first][n] - UP_DOWN for n in members)
            row += f"{mean:<7.3f}" + (f"{f'+{up} / -{down}':<15s}" if m != first else " " * 15)
        print(row)
    for m in methods[1:]:
        for part in PARTS:
            moved = sorted((n for n in per if per[n]["part"] == part),
                           key=lambda n: auc[m][n] - auc[first][n])
            print(f"{m} {part}: lowest " + ", ".join(
                f"{n} {auc[first][n]:.3f}->{auc[m][n]:.3f}" for n in moved[:3]) + "; highest "
                + ", ".join(f"{n} {auc[first][n]:.3f}->{auc[m][n]:.3f}" for n in moved[-3:]))
    return 0


def padded_track(config, params, pad_hw, lost_flags: list):
    """``track(frames, runs)`` for :func:`jvtrack.robustness.evaluate`: each run of the vote
    tracker on the frames zero-padded to ``pad_hw``, in chunks of ``api.CHUNK`` frames; each
    run's (T - start,) bool ``lost`` flags (the first frame's False) are appended to
    ``lost_flags``."""
    tracker = vote.TRACKER

    def one(frames, box):
        h, w = frames.shape[1:3]
        hw = jnp.asarray((h, w), jnp.int32)
        buffer = np.zeros((api.CHUNK, *pad_hw, 3), np.uint8)
        buffer[0, :h, :w] = frames[0]
        carry = driver.init_state(tracker, jnp.asarray(buffer[0]), jnp.asarray(box, jnp.float32),
                                  hw, config=config, params=params)
        out, lost = [np.asarray(box, np.float32)[None]], [np.zeros(1, bool)]
        for start in range(1, len(frames), api.CHUNK):
            chunk = frames[start:start + api.CHUNK]
            buffer[:len(chunk), :h, :w] = chunk
            carry, outs = driver.track_chunk(tracker, carry, jnp.asarray(buffer),
                                             jnp.int32(len(chunk)), hw, config=config,
                                             params=params)
            out.append(np.asarray(outs.box)[:len(chunk)])
            lost.append(np.asarray(outs.lost)[:len(chunk)])
        lost_flags.append(np.concatenate(lost))
        return np.concatenate(out)

    def track(frames, runs):
        return [one(frames[s:], b) for s, b in zip(runs.starts, runs.boxes)]

    return track


def speed(name: str, setups: dict, repeats: int) -> int:
    """Median tracking FPS of each variant on sequence ``name`` (the module docstring)."""
    seq, = sequences.find_sequences([shared_data.path("tracking"), shared_data.path("train")],
                                    names=[name])
    frames = sequences.load_frames(seq)
    fps = {m: [] for m in setups}
    for _ in range(repeats):
        for m, (config, params) in setups.items():
            timed = api.track_timed(frames, seq.boxes[0], method="vote", config=config,
                                    params=params, repeats=1)
            fps[m].append((len(frames) - 1) / timed.track_s)
    first = float(np.median(next(iter(fps.values()))))
    for m, values in fps.items():
        print(f"{m}: {np.median(values):.1f} FPS (runs {', '.join(f'{v:.1f}' for v in values)}; "
              f"{np.median(values) / first:.3f} x the first)")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--part", choices=(*PARTS, "all"), default="all")
    parser.add_argument("--names", nargs="+", metavar="NAME", help="only these sequences")
    parser.add_argument("--gray", choices=("add", "only"),
                        help="also (add) or only (only) the gray versions, NAME:gray")
    parser.add_argument("--variant", action="append", default=[], metavar="NAME[:KEY=VALUE]",
                        type=lambda text: tracker_variants.parse(text, vote.TRACKER,
                                                                 {"default": {}}))
    parser.add_argument("--pad", nargs=2, type=int, default=(720, 1280), metavar=("H", "W"))
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--speed", metavar="NAME", help="time the variants on this sequence")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--summary", metavar="FILE", help="summarize a --json file")
    args = parser.parse_args(argv)
    if args.summary:
        return summary(args.summary)
    record = run_record.start()
    variants = dict([("default", {})] + args.variant)
    setups = {f"vote:{n}" if n != "default" else "vote": tracker_variants.setup(o, vote.TRACKER)
              for n, o in variants.items()}
    if args.speed:
        return speed(args.speed, setups, args.repeats)
    seqs = sequences.find_sequences([shared_data.path("tracking"), shared_data.path("train")],
                                    names=args.names or None)
    if args.part != "all":
        seqs = [s for s in seqs if tables.split_part(s.name) == args.part]
    if args.gray == "only":
        seqs = [sequences.gray_version(s) for s in seqs]
    elif args.gray == "add":
        seqs = [v for s in seqs for v in (s, sequences.gray_version(s))]
    pad = tuple(args.pad)
    flags = {m: [] for m in setups}
    tracks = {m: padded_track(c, p, pad, flags[m]) for m, (c, p) in setups.items()}
    lost_counts = {m: np.zeros(4, int) for m in setups}  # lost & absent, absent, lost & present,
    # present
    def stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    done, groups = {}, {}
    seconds = {m: {"OPE": 0.0} for m in setups}
    partial = False
    try:
        for seq in seqs:
            frames = sequences.load_frames(seq)
            if frames.shape[1] > pad[0] or frames.shape[2] > pad[1]:
                raise SystemExit(f"{seq.name}: frames {frames.shape[1:3]} exceed --pad {pad}")
            done[seq.name] = {}
            for m, track in tracks.items():
                start = time.perf_counter()
                _, _, pooled = robustness.evaluate("OPE", frames, seq.boxes, track=track)
                seconds[m]["OPE"] += time.perf_counter() - start
                done[seq.name][m] = {"OPE": pooled}
                absent = ~np.isfinite(np.asarray(seq.boxes, np.float64)).all(axis=1)
                lost = flags[m][-1]
                lost_counts[m] += (np.sum(lost & absent), np.sum(absent), np.sum(lost & ~absent),
                                   np.sum(~absent))
            groups[seq.name] = attribute_groups(seq.name, seq.boxes, frames.shape[1:3],
                                                mean_saturation(frames))
            print(f"{seq.name}: " + "; ".join(
                f"{m} {float(r['OPE'].auc):.3f} (lost {int(np.sum(flags[m][-1]))})"
                for m, r in done[seq.name].items()), flush=True)
    except KeyboardInterrupt:
        partial = True
    if not done:
        return 1
    methods = list(setups)
    tables.print_tables(done, groups, seconds, methods, ["OPE"], partial)
    print()
    print("lost flags against the ground truth's absent (NaN) rows, all sequences:")
    for m, (la, a, lp, p) in lost_counts.items():
        print(f"  {m}: lost on {la} of {a} absent frames, on {lp} of {p} frames with a target")
    if args.json:
        run_record.write(args.json, {**record, "partial": partial, "seconds": seconds,
                                     "variants": variants, "pad": pad},
                         tables.results_json(done, groups, methods, ["OPE"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
