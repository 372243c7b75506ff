"""The color tracker's three defaults fitted to the six, checked on all shared sequences.

    python benchmarks/color_defaults.py [--sequences DIR...] [--families NAME...] \
        [--start FRACTION] [--json FILE]

Default: the 19 shared sequences, ``../shared/data/tracking`` ("the six", the first folder)
and ``../shared/data/train`` (the 13, every further folder). One default varies at a time
around its value, every other parameter at its default (``color.default_params``):

- ``thresholds``: the Lambda thresholds (``track_threshold``, ``lost_threshold``), five pairs;
- ``seg_threshold``: the silhouette's corrected-confidence threshold, 0.2 to 0.4, and 0 and 0.1
  (0: every pixel with a positive vote, eq. 4.1, in either model);
- ``size_bounds``: the per-frame size bounds, ``max_scale_change`` = ``max_aspect_change``, 0.01
  to 0.05, and 0.1 (the 0.9 to 1.1 scale search of the vote tracker's setup, 5.3.1).

Each setting is one :func:`jvtrack.sweep` call over all sequences (padded batches, compiled
once per batch shape). Prints, per family and value, the mean OPE AUC over all sequences, over
the six and over the others, how many sequences gain or lose more than 0.02 against the default
(issue 13's rule: look at the distribution, not the mean), then every sequence's AUC change
from the default. ``--start`` restarts every sequence at that fraction of its length (its
first annotated frame from there; a cheap second start, as OTB's TRE). ``--json`` also writes
every AUC. About 2.5 minutes of compilation, then
about 15 s a setting on this 2-core machine.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from jvtrack import evaluation, sequences, sweep
from jvtrack.trackers import color

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
MARGIN = 0.02  # an AUC change larger than this counts as a gain / loss
FAMILIES = {
    "thresholds": [dict(track_threshold=t, lost_threshold=lo) for t, lo in
                   ((0.2, 0.05), (0.25, 0.1), (0.3, 0.1), (0.35, 0.1), (0.4, 0.15))],
    "seg_threshold": [dict(seg_threshold=v) for v in (0.0, 0.1, 0.2, 0.25, 0.3, 0.35, 0.4)],
    "size_bounds": [dict(max_scale_change=v, max_aspect_change=v)
                    for v in (0.01, 0.02, 0.03, 0.05, 0.1)],
}


def label(overrides: dict) -> str:
    """Short column label of a setting: its values joined by '/'."""
    return "/".join(f"{v:g}" for v in overrides.values())


def params_key(overrides: dict) -> tuple:
    """The full parameter values of a setting (identical settings are run once)."""
    return tuple(float(v) for v in color.default_params(**overrides))


def print_family(name, settings, auc, default_auc, names, six):
    """One family's summary rows and per-sequence changes (AUC arrays (B,) per setting)."""
    other = ~six
    print(f"\n{name}: {', '.join(settings[0])} (others at their defaults)")
    head = (f"{'value':<12}{f'all ({len(names)})':>10}{f'six ({six.sum()})':>10}"
            f"{f'other ({other.sum()})':>12}{f'up >{MARGIN:g}':>9}{f'down >{MARGIN:g}':>11}")
    print(head)
    print("-" * len(head))
    for s, a in zip(settings, auc):
        d = a - default_auc
        print(f"{label(s):<12}{a.mean():>10.3f}{a[six].mean():>10.3f}{a[other].mean():>12.3f}"
              f"{int((d > MARGIN).sum()):>9}{int((d < -MARGIN).sum()):>11}")
    print("AUC change from the default, per sequence (the first folder's first)")
    print(f"{'sequence':<19}{'default':>9}" + "".join(f"{label(s):>11}" for s in settings))
    for b, n in enumerate(names):
        print(f"{n:<19}{default_auc[b]:>9.3f}"
              + "".join(f"{a[b] - default_auc[b]:>+11.3f}" for a in auc))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequences", nargs="+", metavar="DIR",
                        default=[str(DATA / "tracking"), str(DATA / "train")],
                        help="folders of sequences; the first one's are 'the six'")
    parser.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    parser.add_argument("--start", type=float, default=0.0, metavar="FRACTION",
                        help="start every sequence at this fraction of its length (0 <= F < 1)")
    parser.add_argument("--json", metavar="FILE", help="also write every AUC here")
    args = parser.parse_args(argv)
    if not 0.0 <= args.start < 1.0:
        parser.error(f"--start must be in [0, 1), got {args.start}")

    items, six = [], []
    for i, folder in enumerate(args.sequences):
        for seq in sequences.find_sequences(folder):
            ok = np.asarray(evaluation.valid_boxes(seq.boxes))
            first = int(np.flatnonzero(ok & (np.arange(len(ok)) >= args.start * len(ok)))[0])
            frames = sequences.load_frames(seq)
            items.append((seq.name, frames[first:], seq.boxes[first:]))
            six.append(i == 0)
    names, six = [n for n, _, _ in items], np.array(six)
    print(f"{len(items)} sequences, {sum(len(f) for _, f, _ in items)} frames", file=sys.stderr)

    runs = {}  # params_key -> (B,) AUC
    todo = [{}] + [s for f in args.families for s in FAMILIES[f]]
    start = time.perf_counter()
    for overrides in tqdm(todo, desc="settings", file=sys.stderr):
        key = params_key(overrides)
        if key not in runs:
            result = sweep(items, {}, method="color", params=color.default_params(**overrides))
            runs[key] = result.auc[0]
    seconds = time.perf_counter() - start
    default_auc = runs[params_key({})]
    print(f"color tracker, OPE AUC from {args.start:g} of each sequence's length; default: "
          f"{default_auc.mean():.3f} over {len(names)}, "
          f"{default_auc[six].mean():.3f} over the six, {default_auc[~six].mean():.3f} over the "
          f"other {(~six).sum()}; {len(runs)} settings in {seconds:.0f} s")
    for f in args.families:
        settings = FAMILIES[f]
        print_family(f, settings, [runs[params_key(s)] for s in settings], default_auc, names,
                     six)
    if args.json:
        Path(args.json).write_text(json.dumps({
            "sequences": names, "six": six.tolist(), "default": default_auc.tolist(),
            "families": {f: [{"setting": s, "auc": runs[params_key(s)].tolist()}
                             for s in FAMILIES[f]] for f in args.families},
        }, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
