"""OTB's OPE, TRE and SRE (jvtrack.robustness) for jvtrack's and OpenCV's trackers, per
sequence, over all sequences and per attribute group.

    python benchmarks/robustness.py [--sequences DIR...] [--names NAME...] \
        [--methods color vote] [--opencv CSRT MIL KCF] [--protocols OPE TRE SRE] \
        [--vote NAME[:KEY=VALUE,...]] [--color NAME:KEY=VALUE,...] [--json FILE]
    python benchmarks/robustness.py --merge FILE [FILE...]

Default: the 19 shared sequences (``../shared/data/tracking`` and ``../shared/data/train``),
jvtrack's color and vote trackers, OpenCV's CSRT, MIL and KCF (in opencv-contrib; see
benchmarks/README.md), all three protocols. ``--vote`` adds the vote tracker with a variant's
overrides (as in benchmarks/vote_scale.py, e.g. ``--vote fw6:filter_weight=6``),
named ``vote:NAME``, and ``--color`` the color tracker with a variant's (``--color
slow:size_rate=0.5``), named ``color:NAME`` (benchmarks/tracker_variants.py). Prints one line
per sequence as it is done, then the mean AUC (each sequence weighs the same) per method and
protocol over all sequences and per attribute group, and the wall time of each method. Stopped
early (Ctrl-C or SIGTERM, e.g. from ``timeout``), it prints the tables of the sequences done so
far, marked partial. ``--merge`` tracks nothing: it prints the same tables from the ``--json``
files of earlier runs, so a long run can be split into processes by method (e.g. one per core)
and read as one; each method and protocol comes from one file.

Attribute groups (a sequence may be in several):

- ``scale``: sqrt(max / min ground-truth box area) >= 2 (the train README's "Scale" measure);
- ``small``: the first box covers less than 0.5 % of the frame;
- ``occlusion``: OCC in OTB's attribute lists (Biker, Girl) or "occlusion" in the train
  README's attributes (Coke, Tiger1, Soccer, Skating1, vot14_car);
- ``aerial``: the train README's aerial sequences (DTB70 and UAV123 footage).

jvtrack's runs are tracked as streams in threads (``jvtrack.robustness.track_runs``), so each
frame size compiles once per method; OpenCV's run one after another in this process (one
OpenCV thread, as in benchmarks/opencv_trackers.py; MIL's results depend on the runs before
it in the same process, see there).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
import tracker_variants  # noqa: E402
from opencv_trackers import OPENCV_METHODS, opencv_constructor, track_opencv  # noqa: E402
from vote_scale import VARIANTS  # noqa: E402

from jvtrack import evaluation, robustness, sequences  # noqa: E402
from jvtrack.trackers import METHODS, color, vote  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
OCCLUSION = frozenset({"Biker", "Girl", "Coke", "Tiger1", "Soccer", "Skating1", "vot14_car"})
AERIAL = frozenset({"dtb70_Surfing06", "uav123_wakeboard7", "uav123_boat1"})
GROUPS = ("scale", "occlusion", "aerial", "small")


def attribute_groups(seq, image_hw) -> set[str]:
    """The groups of :data:`GROUPS` a sequence belongs to (see the module docstring)."""
    b = seq.boxes
    ok = np.asarray(evaluation.valid_boxes(b))
    area = b[ok, 2] * b[ok, 3]
    groups = set()
    if np.sqrt(area.max() / area.min()) >= 2:
        groups.add("scale")
    if area[0] < 0.005 * image_hw[0] * image_hw[1]:
        groups.add("small")
    if seq.name in OCCLUSION:
        groups.add("occlusion")
    if seq.name in AERIAL:
        groups.add("aerial")
    return groups


def opencv_track(method):
    """``track(frames, runs)`` for :func:`jvtrack.robustness.evaluate`: each run of an OpenCV
    tracker on the BGR frames from its start."""

    def track(frames, runs):
        bgr = [cv2.cvtColor(f, cv2.COLOR_RGB2BGR) for f in frames]
        return [track_opencv(method, bgr[s:], box)[0] for s, box in zip(runs.starts, runs.boxes)]

    return track


def mean_auc(results, names) -> float:
    """Mean AUC over the named sequences' pooled metrics."""
    return float(evaluation.mean_metrics([results[n] for n in names]).auc)


def print_tables(done, groups, seconds, methods, protocols, partial):
    """The tables of ``done[sequence][method][protocol]`` (pooled metrics); a method's rows only
    for the protocols it has, ``seconds[method][protocol]`` where known."""
    names = list(done)
    print()
    print(f"mean AUC over {len(names)} sequences{' (PARTIAL: stopped early)' if partial else ''}"
          "; each sequence weighs the same, TRE/SRE frames pooled over runs per sequence")
    members = {g: [n for n in names if g in groups[n]] for g in GROUPS}
    w = max(8, *(len(m) + 1 for m in methods))  # method column width
    head = f"{'method':<{w}}{'protocol':<10}{f'all ({len(names)})':>10}" + "".join(
        f"{f'{g} ({len(members[g])})':>15}" for g in GROUPS) + f"{'seconds':>10}"
    print(head)
    print("-" * len(head))
    for m in methods:
        for p in (p for p in protocols if p in done[names[0]][m]):
            per = {n: done[n][m][p] for n in names}
            row = f"{m:<{w}}{p:<10}{mean_auc(per, names):>10.3f}" + "".join(
                f"{mean_auc(per, members[g]):>15.3f}" if members[g] else f"{'-':>15}"
                for g in GROUPS)
            sec = seconds.get(m, {}).get(p)
            print(row + (f"{sec:>10.0f}" if sec is not None else f"{'-':>10}"))
    for g in GROUPS:
        print(f"  {g}: {', '.join(members[g]) or '-'}")
    for p in protocols:
        have = [m for m in methods if p in done[names[0]][m]]
        print()
        print(f"{p} AUC per sequence")
        print(f"{'sequence':<19}" + "".join(f"{m:>{w}}" for m in have))
        for n in names:
            print(f"{n:<19}" + "".join(f"{float(done[n][m][p].auc):>{w}.3f}" for m in have))


def load_runs(paths):
    """``(done, groups, methods, protocols)`` of earlier runs' ``--json`` files, merged.

    The files must cover the same sequences; each (method, protocol) may come from one file only
    (a method's OPE from one run and its TRE from another is fine). Raises ``ValueError`` naming
    the file and the problem.
    """
    done, groups, source = {}, {}, {}
    for index, path in enumerate(paths):
        try:
            run = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as error:
            raise ValueError(f"{path}: not a readable JSON file ({error})") from None
        if not isinstance(run, dict) or not run:
            raise ValueError(f"{path}: expected the per-sequence object that --json writes")
        if groups and set(run) != set(groups):
            raise ValueError(f"{path}: its sequences differ from {paths[0]}'s: only in this "
                             f"file {sorted(set(run) - set(groups))}, missing "
                             f"{sorted(set(groups) - set(run))}")
        for name, entry in run.items():
            if not isinstance(entry, dict) or not all(
                    isinstance(v, dict) for k, v in entry.items() if k != "groups"):
                raise ValueError(f"{path}: {name}: expected {{method: {{protocol: metrics}}}}")
            groups[name] = set(entry.get("groups", ()))
            for method, by_protocol in entry.items():
                if method == "groups":
                    continue
                for protocol, values in by_protocol.items():
                    if protocol not in robustness.PROTOCOLS:
                        raise ValueError(f"{path}: {name} {method}: unknown protocol {protocol!r}")
                    key = (method, protocol)
                    if source.setdefault(key, index) != index:
                        raise ValueError(f"{path}: {method} {protocol} is also in "
                                         f"{paths[source[key]]}")
                    try:
                        metrics = evaluation.metrics_from_dict(values)
                    except ValueError as error:
                        raise ValueError(f"{path}: {name} {method} {protocol}: {error}") from None
                    done.setdefault(name, {}).setdefault(method, {})[protocol] = metrics
    if not source:
        raise ValueError(f"{', '.join(paths)}: no method's metrics in them")
    for name in groups:
        for (method, protocol), index in source.items():
            if protocol not in done.get(name, {}).get(method, {}):
                raise ValueError(f"{paths[index]}: {name} lacks {method} {protocol}")
    methods = list(dict.fromkeys(m for m, _ in source))
    protocols = [p for p in robustness.PROTOCOLS if any(pp == p for _, pp in source)]
    return done, groups, methods, protocols


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequences", nargs="+", metavar="DIR",
                        default=[str(DATA / "tracking"), str(DATA / "train")])
    parser.add_argument("--names", nargs="+", metavar="NAME", help="only these sequences")
    parser.add_argument("--methods", nargs="*", default=["color", "vote"], choices=METHODS)
    parser.add_argument("--opencv", nargs="*", default=["CSRT", "MIL", "KCF"],
                        choices=OPENCV_METHODS)
    parser.add_argument("--protocols", nargs="+", default=list(robustness.PROTOCOLS),
                        choices=robustness.PROTOCOLS)
    parser.add_argument("--vote", action="append", default=[], metavar="NAME[:KEY=VALUE,...]",
                        type=lambda text: tracker_variants.parse(text, vote.TRACKER, VARIANTS),
                        help="also the vote tracker with these overrides (repeat)")
    parser.add_argument("--color", action="append", default=[], metavar="NAME:KEY=VALUE,...",
                        type=lambda text: tracker_variants.parse(text, color.TRACKER),
                        help="also the color tracker with these overrides (repeat)")
    parser.add_argument("--json", metavar="FILE", help="also write per-sequence metrics here")
    parser.add_argument("--merge", nargs="+", metavar="FILE",
                        help="track nothing: print the tables of earlier runs' --json files, "
                             "their methods side by side")
    args = parser.parse_args(argv)
    if args.merge:
        try:
            done, groups, methods, protocols = load_runs(args.merge)
        except ValueError as error:
            parser.error(str(error))
        print_tables(done, groups, {}, methods, protocols, partial=False)
        return 0

    for m in args.opencv:  # before any work: say what to install when a tracker is missing
        opencv_constructor(m)
    cv2.setNumThreads(1)
    try:
        seqs = sequences.find_sequences(args.sequences, names=args.names or None)
    except sequences.SequenceError as error:
        parser.error(str(error))
    options = {f"{tracker.name}:{name}": dict(zip(("config", "params"),
                                                  tracker_variants.setup(overrides, tracker)))
               for tracker, chosen in ((vote.TRACKER, args.vote), (color.TRACKER, args.color))
               for name, overrides in chosen}
    methods = list(args.methods) + list(options) + list(args.opencv)
    print(f"{len(seqs)} sequences, {sum(s.num_frames for s in seqs)} frames; methods "
          f"{', '.join(methods)}; protocols {', '.join(args.protocols)}", file=sys.stderr)

    def stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    done, groups = {}, {}
    seconds = {m: dict.fromkeys(args.protocols, 0.0) for m in methods}
    partial = False
    try:
        for seq in tqdm(seqs, desc="sequences", file=sys.stderr):
            frames = sequences.load_frames(seq)
            result = {}
            for m in methods:
                track = opencv_track(m) if m in args.opencv else None
                result[m] = {}
                for p in args.protocols:
                    start = time.perf_counter()
                    _, _, pooled = robustness.evaluate(
                        p, frames, seq.boxes, method=m.partition(":")[0], track=track,
                        **options.get(m, {}))
                    seconds[m][p] += time.perf_counter() - start
                    result[m][p] = pooled
            done[seq.name] = result
            groups[seq.name] = attribute_groups(seq, frames.shape[1:3])
            print(f"{seq.name}: " + "; ".join(
                f"{m} " + " ".join(f"{p} {float(result[m][p].auc):.3f}" for p in args.protocols)
                for m in methods), flush=True)
    except KeyboardInterrupt:
        partial = True
    if not done:
        print("stopped before any sequence was done", file=sys.stderr)
        return 1
    print_tables(done, groups, seconds, methods, args.protocols, partial)
    if args.json:
        out = {n: {"groups": sorted(groups[n]),
                   **{m: {p: evaluation.metrics_to_dict(r[m][p]) for p in args.protocols}
                      for m in methods}}
               for n, r in done.items()}
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
