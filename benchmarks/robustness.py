"""OTB's OPE, TRE and SRE (jvtrack.robustness) for jvtrack's and OpenCV's trackers, per
sequence, over all sequences and per attribute group.

    python benchmarks/robustness.py [--sequences DIR...] [--names NAME...] [--gray add|only] \
        [--part tuning|checking|all] [--methods color vote] [--opencv CSRT MIL KCF] \
        [--protocols OPE TRE SRE] [--vote NAME[:KEY=VALUE,...]] [--color NAME:KEY=VALUE,...] \
        [--concept NAME:KEY=VALUE,...] [--json FILE]
    python benchmarks/robustness.py --merge FILE [FILE...] [--common] [--replace] [--json FILE]

Default: the 28 shared sequences (``../shared/data/tracking`` and ``../shared/data/train``, found
by :mod:`jvtrack.shared_data`), jvtrack's color and vote trackers, OpenCV's CSRT, MIL and KCF
(in opencv-contrib; see benchmarks/README.md), all three protocols. ``--gray add`` also runs
each sequence's gray version (``NAME:gray``, :func:`jvtrack.sequences.gray_version`), ``--gray
only`` runs the gray versions alone; ``--part tuning`` or ``--part checking`` keeps one part of
benchmarks/development_split.py (a gray version is in its original's part). ``--vote`` adds the
vote tracker with a variant's overrides (as in benchmarks/vote_scale.py, e.g. ``--vote
fw6:filter_weight=6``), named ``vote:NAME``, and ``--color`` the color tracker with a variant's
(``--color slow:size_rate=0.5``), named ``color:NAME``, and ``--concept`` the concept tracker's
(``--concept siamese:localizer=siamese``), named ``concept:NAME``
(benchmarks/tracker_variants.py). Prints one line per sequence as it is done, then the mean
AUC (each sequence weighs the same) per method and protocol over all sequences, over the
originals and the gray versions of each part, per attribute group (benchmarks/sequence_groups.py,
each with its count of sequences), the five sequences of lowest AUC per method and protocol (of
the originals and of the gray versions), and the wall time of each method. Stopped
early (Ctrl-C or SIGTERM, e.g. from ``timeout``), it prints the tables of the sequences done so
far, marked partial. ``--merge`` tracks nothing: it prints the same tables from the ``--json``
files of earlier runs (and, with ``--json``, writes them as one file), so a long run can be
split into processes by method (e.g. one per core) and read as one; each method and protocol
comes from one file (with ``--replace``, the last file that holds it: a method measured again
after a change), and ``--common`` keeps the sequences that every file holds (for runs stopped
early). ``--json`` writes ``{"run": ..., "results": {"sequences": {NAME:
{"groups": [...], "part": ..., METHOD: {PROTOCOL: metrics}}}, "means": {METHOD: {PROTOCOL:
{SET: AUC}}}}}`` (benchmarks/run_record.py; SET as the tables' columns).

``--ray [ADDRESS]`` tracks every run (jvtrack's and OpenCV's) on Ray actors instead
(:mod:`jvtrack.distributed`: a local Ray started for the run, or the cluster at ADDRESS;
``--ray-workers N`` actors), each task's boxes written under ``--ray-out`` as it finishes, so a
stopped run resumes where it stopped; the tables are then made as below from those boxes (the
same tables; MIL's excepted, whose results depend on the runs before it in its process), and
the seconds are the actors' tracking time.

jvtrack's runs are tracked as streams in threads (``jvtrack.robustness.track_runs``), so each
frame size compiles once per method; OpenCV's run one after another in this process (one
OpenCV thread, as in benchmarks/opencv_trackers.py; MIL's results depend on the runs before
it in the same process, see there).
"""

from __future__ import annotations

import argparse
import functools
import json
import signal
import sys
import time
from pathlib import Path

import cv2
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_record  # noqa: E402
import tracker_variants  # noqa: E402
from development_split import PARTS, part_of  # noqa: E402
from opencv_trackers import OPENCV_METHODS, opencv_constructor, track_opencv  # noqa: E402
from sequence_groups import GROUPS, attribute_groups, mean_saturation  # noqa: E402
from vote_scale import VARIANTS  # noqa: E402

from jvtrack import evaluation, robustness, sequences, shared_data  # noqa: E402
from jvtrack.trackers import METHODS, color, concept, vote  # noqa: E402

WORST = 5  # sequences listed per method and protocol, lowest AUC first
NOT_METHODS = ("groups", "part")  # the keys of a --json sequence entry that are not methods


def opencv_track(method):
    """``track(frames, runs)`` for :func:`jvtrack.robustness.evaluate`: each run of an OpenCV
    tracker on the BGR frames from its start."""

    def track(frames, runs):
        bgr = [cv2.cvtColor(f, cv2.COLOR_RGB2BGR) for f in frames]
        return [track_opencv(method, bgr[s:], box)[0] for s, box in zip(runs.starts, runs.boxes)]

    return track


def opencv_run(method, frames, box):
    """One run of an OpenCV tracker on RGB frames from its start (a --ray setting: a Ray
    actor calls it, on one OpenCV thread)."""
    cv2.setNumThreads(1)
    return track_opencv(method, [cv2.cvtColor(f, cv2.COLOR_RGB2BGR) for f in frames], box)[0]


def track_on_ray(args, seqs, methods, options):
    """Every run of every (sequence, method, protocol) tracked on Ray (``--ray``), each task's
    boxes written under ``--ray-out``; returns ``track(name, method, protocol)``: the
    ``track(frames, runs)`` of :func:`jvtrack.robustness.evaluate` that hands back those boxes,
    and ``seconds[method][protocol]``, the actors' tracking time."""
    from jvtrack import distributed

    settings = [functools.partial(opencv_run, m) if m in args.opencv
                else dict(method=m.partition(":")[0], **options.get(m, {})) for m in methods]
    labels = [distributed.label(options.get(m, {})) for m in methods]
    runs = []
    for i, seq in enumerate(seqs):
        image_hw = next(iter(sequences.iter_frames(seq, prefetch=1))).shape[:2]
        for j, m in enumerate(methods):
            for p in args.protocols:
                runs += robustness.cluster_runs(
                    robustness.protocol_runs(p, seq.boxes, image_hw=image_hw),
                    key=f"{seq.name}/{m}/{labels[j]}/{p}", sequence=i, setting=j)
    with distributed.connect(address=args.ray, workers=args.ray_workers,
                             python_path=[Path(__file__).resolve().parent]) as cluster:
        outcome = cluster.run(seqs, settings, runs, folder=args.ray_out, desc="robustness")
    print(f"Ray: {outcome.ran} of {outcome.tasks} tasks tracked, the others read from "
          f"{args.ray_out}", file=sys.stderr)
    seconds = {m: dict.fromkeys(args.protocols, 0.0) for m in methods}
    for run in runs:
        _, m, _, p, _ = run.key.rsplit("/", 4)
        seconds[m][p] += outcome.tracked[run.key].seconds

    def track(name, m, p):
        key = f"{name}/{m}/{labels[methods.index(m)]}/{p}"
        return lambda frames, runs: [outcome.tracked[f"{key}/{r}"].boxes
                                     for r in range(len(runs.starts))]

    return track, seconds


def mean_auc(results, names) -> float:
    """Mean AUC over the named sequences' pooled metrics."""
    return float(evaluation.mean_metrics([results[n] for n in names]).auc)


def split_part(name: str) -> str | None:
    """The part of benchmarks/development_split.py a sequence is in; None for one outside it
    (a sequence of ``--sequences`` other than the shared ones)."""
    try:
        return part_of(name)
    except KeyError:
        return None


def name_sets(names, groups) -> dict[str, list[str]]:
    """The tables' columns: ``"all"``, then ``"originals"`` / ``"gray versions"``, each whole and
    per part (``"originals tuning"``, ...), where they hold a sequence, then each group of
    :data:`GROUPS` (also where empty)."""
    gray = [n for n in names if n.endswith(sequences.GRAY_SUFFIX)]
    kinds = {"originals": [n for n in names if n not in gray], "gray versions": gray}
    sets = {"all": list(names)}
    for kind, members in kinds.items():
        sets[kind] = members
        for part in PARTS:
            sets[f"{kind} {part}"] = [n for n in members if split_part(n) == part]
    sets = {k: v for k, v in sets.items() if v}
    sets.update({g: [n for n in names if g in groups[n]] for g in GROUPS})
    return sets


def means(done, groups, methods, protocols) -> dict:
    """``{method: {protocol: {set: mean AUC}}}`` over :func:`name_sets` (None for an empty set)."""
    sets = name_sets(list(done), groups)
    first = next(iter(done.values()))
    return {m: {p: {k: mean_auc({n: done[n][m][p] for n in v}, v) if v else None
                    for k, v in sets.items()}
                for p in protocols if p in first[m]}
            for m in methods}


def print_tables(done, groups, seconds, methods, protocols, partial):
    """The tables of ``done[sequence][method][protocol]`` (pooled metrics); a method's rows only
    for the protocols it has, ``seconds[method][protocol]`` where known."""
    names = list(done)
    sets = name_sets(names, groups)
    table = means(done, groups, methods, protocols)
    print()
    print(f"mean AUC over {len(names)} sequences{' (PARTIAL: stopped early)' if partial else ''}"
          "; each sequence weighs the same, TRE/SRE frames pooled over runs per sequence; "
          "(n) = sequences in the set")
    w = max(8, *(len(m) + 1 for m in methods))  # method column width
    columns = [k for k in sets if k not in GROUPS], list(GROUPS)
    for keys in columns:
        head = f"{'method':<{w}}{'protocol':<10}" + "".join(
            f"{f'{k} ({len(sets[k])})':>{max(12, len(k) + 6)}}" for k in keys)
        if keys is columns[0]:
            head += f"{'seconds':>10}"
        print()
        print(head)
        print("-" * len(head))
        for m in methods:
            for p in table[m]:
                row = f"{m:<{w}}{p:<10}" + "".join(
                    f"{table[m][p][k]:>{max(12, len(k) + 6)}.3f}" if sets[k]
                    else f"{'-':>{max(12, len(k) + 6)}}" for k in keys)
                if keys is columns[0]:
                    sec = seconds.get(m, {}).get(p)
                    row += f"{sec:>10.0f}" if sec is not None else f"{'-':>10}"
                print(row)
    print()
    for g in GROUPS:
        print(f"  {g} ({len(sets[g])}): {', '.join(sets[g]) or '-'}")
    print()
    print(f"the {WORST} sequences of lowest AUC, of the originals and of the gray versions")
    for m in methods:
        for p in table[m]:
            for kind in ("originals", "gray versions"):
                worst = sorted(sets.get(kind, ()), key=lambda n: float(done[n][m][p].auc))
                if worst:
                    print(f"  {m} {p} {kind}: " + ", ".join(
                        f"{n} {float(done[n][m][p].auc):.3f}" for n in worst[:WORST]))
    n_w = max(19, *(len(n) + 1 for n in names))
    for p in protocols:
        have = [m for m in methods if p in done[names[0]][m]]
        print()
        print(f"{p} AUC per sequence")
        print(f"{'sequence':<{n_w}}" + "".join(f"{m:>{w}}" for m in have))
        for n in names:
            print(f"{n:<{n_w}}" + "".join(f"{float(done[n][m][p].auc):>{w}.3f}" for m in have))


def results_json(done, groups, methods, protocols) -> dict:
    """The ``results`` of a ``--json`` file (the module docstring)."""
    per = {n: {"groups": sorted(groups[n]), "part": split_part(n),
               **{m: {p: evaluation.metrics_to_dict(r[m][p]) for p in protocols if p in r[m]}
                  for m in methods}}
           for n, r in done.items()}
    return {"sequences": per, "means": means(done, groups, methods, protocols)}


def load_runs(paths, *, common: bool = False, replace: bool = False):
    """``(done, groups, methods, protocols, records)`` of earlier runs' ``--json`` files, merged;
    ``records`` holds each file's own run record (its command, date, versions and load) with
    its path as ``"file"``.

    The files must cover the same sequences, or with ``common`` the sequences every file holds
    are kept (those of runs stopped early; the others are named on stderr); each (method,
    protocol) may come from one file only (a method's OPE from one run and its TRE from another
    is fine), or with ``replace`` a later file's replaces an earlier's (a method measured again
    after a change). Raises ``ValueError`` naming the file and the problem.
    """
    runs, records = [], []
    for path in paths:
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as error:
            raise ValueError(f"{path}: not a readable JSON file ({error})") from None
        run = data.get("results", {}).get("sequences") if isinstance(data, dict) else None
        if not isinstance(run, dict) or not run:
            raise ValueError(f"{path}: expected the {{'run', 'results': {{'sequences'}}}} "
                             "object that --json writes")
        runs.append(run)
        records.append({"file": path, **data.get("run", {})})
    if common:
        keep = set.intersection(*(set(run) for run in runs))
        dropped = sorted(set().union(*runs) - keep)
        if dropped:
            print(f"--common: left out {len(dropped)} sequences not in every file: "
                  f"{', '.join(dropped)}", file=sys.stderr)
        runs = [{n: e for n, e in run.items() if n in keep} for run in runs]
    done, groups, source = {}, {}, {}
    for index, (path, run) in enumerate(zip(paths, runs)):
        if not run:
            raise ValueError(f"{path}: no sequence in common with the other files")
        if groups and set(run) != set(groups):
            raise ValueError(f"{path}: its sequences differ from {paths[0]}'s: only in this "
                             f"file {sorted(set(run) - set(groups))}, missing "
                             f"{sorted(set(groups) - set(run))}")
        for name, entry in run.items():
            if not isinstance(entry, dict) or not all(
                    isinstance(v, dict) for k, v in entry.items() if k not in NOT_METHODS):
                raise ValueError(f"{path}: {name}: expected {{method: {{protocol: metrics}}}}")
            groups[name] = set(entry.get("groups", ()))
            for method, by_protocol in entry.items():
                if method in NOT_METHODS:
                    continue
                for protocol, values in by_protocol.items():
                    if protocol not in robustness.PROTOCOLS:
                        raise ValueError(f"{path}: {name} {method}: unknown protocol {protocol!r}")
                    key = (method, protocol)
                    if replace:
                        source[key] = index
                    elif source.setdefault(key, index) != index:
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
    return done, groups, methods, protocols, records


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequences", nargs="+", metavar="DIR",
                        help="sequence folders, or folders of them (default: the shared data's "
                             "tracking and train)")
    parser.add_argument("--names", nargs="+", metavar="NAME", help="only these sequences")
    parser.add_argument("--gray", choices=("add", "only"),
                        help="also (add) or only (only) the gray versions, NAME:gray")
    parser.add_argument("--part", choices=(*PARTS, "all"), default="all",
                        help="one part of benchmarks/development_split.py (default: all)")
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
    parser.add_argument("--concept", action="append", default=[], metavar="NAME:KEY=VALUE,...",
                        type=lambda text: tracker_variants.parse(text, concept.TRACKER),
                        help="also the concept tracker with these overrides (repeat)")
    parser.add_argument("--json", metavar="FILE", help="also write per-sequence metrics here")
    parser.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                        help="track on Ray: a local Ray started for the run (no ADDRESS) or the "
                             "cluster at ADDRESS (jvtrack.distributed); each task's boxes are "
                             "written under --ray-out, so a stopped run resumes there")
    parser.add_argument("--ray-workers", type=int, metavar="N",
                        help="with --ray: Ray actors, one CPU each (default: every CPU)")
    parser.add_argument("--ray-out", default="robustness-ray", metavar="DIR",
                        help="with --ray: the tasks' results folder (default: robustness-ray)")
    parser.add_argument("--merge", nargs="+", metavar="FILE",
                        help="track nothing: print the tables of earlier runs' --json files, "
                             "their methods side by side (and write them as one to --json)")
    parser.add_argument("--common", action="store_true",
                        help="with --merge: keep the sequences every file holds (runs stopped "
                             "early), naming the others")
    parser.add_argument("--replace", action="store_true",
                        help="with --merge: a method's protocol in a later file replaces an "
                             "earlier file's (measured again after a change)")
    args = parser.parse_args(argv)
    record = run_record.start()
    if args.merge:
        try:
            done, groups, methods, protocols, records = load_runs(
                args.merge, common=args.common, replace=args.replace)
        except ValueError as error:
            parser.error(str(error))
        print_tables(done, groups, {}, methods, protocols, partial=False)
        if args.json:
            run_record.write(args.json, {**record, "merged": records},
                             results_json(done, groups, methods, protocols))
        return 0

    for m in args.opencv:  # before any work: say what to install when a tracker is missing
        opencv_constructor(m)
    cv2.setNumThreads(1)
    try:
        folders = args.sequences or [shared_data.path("tracking"), shared_data.path("train")]
        seqs = sequences.find_sequences(folders, names=args.names or None)
        if args.part != "all":
            seqs = [s for s in seqs if split_part(s.name) == args.part]
    except (sequences.SequenceError, FileNotFoundError) as error:
        parser.error(str(error))
    if args.gray == "only":
        seqs = [sequences.gray_version(s) for s in seqs]
    elif args.gray == "add":  # each original beside its gray version: a partial run has pairs
        seqs = [v for s in seqs for v in (s, sequences.gray_version(s))]
    options = {f"{tracker.name}:{name}": dict(zip(("config", "params"),
                                                  tracker_variants.setup(overrides, tracker)))
               for tracker, chosen in ((vote.TRACKER, args.vote), (color.TRACKER, args.color),
                                       (concept.TRACKER, args.concept))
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
    if args.ray is not None:
        try:
            on_ray, seconds = track_on_ray(args, seqs, methods, options)
        except KeyboardInterrupt:
            print(f"stopped: the tasks done are in {args.ray_out}; run the same command again "
                  "to go on", file=sys.stderr)
            return 1
        except ValueError as error:  # no ray, no cluster at ADDRESS, --ray-workers < 1
            print(f"error: {error}", file=sys.stderr)
            return 2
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
                        p, frames, seq.boxes, method=m.partition(":")[0],
                        track=track if args.ray is None else on_ray(seq.name, m, p),
                        **options.get(m, {}))
                    if args.ray is None:
                        seconds[m][p] += time.perf_counter() - start
                    result[m][p] = pooled
            done[seq.name] = result
            groups[seq.name] = attribute_groups(seq.name, seq.boxes, frames.shape[1:3],
                                                mean_saturation(frames))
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
        run_record.write(args.json, {**record, "partial": partial, "seconds": seconds},
                         results_json(done, groups, methods, args.protocols))
    return 0


if __name__ == "__main__":
    sys.exit(main())
