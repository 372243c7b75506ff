"""Does the vote tracker's box follow the target's size? AUC and size error against a frozen box.

    python benchmarks/vote_scale.py [--sequences DIR...] [--names NAME...] \
        [--variant NAME[:KEY=VALUE,...]]... [--json FILE]

Default: the 19 shared sequences (``../shared/data/tracking``, "the six", and
``../shared/data/train``), every variant of :data:`VARIANTS` (``default``: the current
defaults; ``chapter5``: chapter 5's observations alone, without the correlation filter, the
defaults before it; ``loose``: chapter 5 alone with a looser scale prior), each tracked by
:func:`jvtrack.track_many` from the first ground-truth box (OPE). Prints per sequence and
variant the OPE AUC and the size error, the mean
``|log(box area / true area)|`` over the frames with valid ground truth, and its signed mean
(``bias``, < 0: the box is too small), beside two frozen-size baselines: ``frozen`` is the
tracker's own boxes with w, h replaced by the first box's, ``true+first`` the true centers with
the first box's size. Both have the same size error (the first box's area against the truth,
whatever the centers), so the size error has one baseline and the AUC two. Then, per variant,
the means over the strong-scale sequences (:data:`SCALE`), over all and over the six, the
ratio of the size error to the frozen one on the scale sequences (issue 13's target: at most
0.5), and how many sequences gain or lose more than 0.02 AUC against the first variant. About
7 minutes of compilation per configuration on this 2-core machine (19 frame shapes), then
about 30 s a variant.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import tracker_variants

import jvtrack
from jvtrack import evaluation, sequences
from jvtrack.trackers import vote

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
SCALE = ("vot14_car", "David", "Soccer", "vot14_ball")
MARGIN = 0.02  # an AUC change larger than this counts as a gain / loss
# chapter 5's observations only, without the correlation filter, and the scale prior of before
CHAPTER5 = dict(appearance=False, scale_floor=0.02)
LOOSE = dict(CHAPTER5, temperature=0.03, scale_floor=0.04)  # a prior the likelihood can overcome
VARIANTS = {  # docs/decisions/18-vote-scale.md, 17-vote-correlation-filter.md
    "default": {},
    "chapter5": dict(CHAPTER5),
    "loose": dict(LOOSE),
}


def size_error(pred, gt) -> float:
    """Mean ``|log(pred area / gt area)|`` over the frames with valid ground truth."""
    ok = np.asarray(evaluation.valid_boxes(gt))
    pred, gt = np.asarray(pred, np.float64)[ok], np.asarray(gt, np.float64)[ok]
    return float(np.mean(np.abs(np.log(pred[:, 2] * pred[:, 3] / (gt[:, 2] * gt[:, 3])))))


def size_bias(pred, gt) -> float:
    """Mean ``log(pred area / gt area)`` (signed: < 0 a box smaller than the target)."""
    ok = np.asarray(evaluation.valid_boxes(gt))
    pred, gt = np.asarray(pred, np.float64)[ok], np.asarray(gt, np.float64)[ok]
    return float(np.mean(np.log(pred[:, 2] * pred[:, 3] / (gt[:, 2] * gt[:, 3]))))


def frozen(boxes, first) -> np.ndarray:
    """``boxes`` (T, 4) with their centers kept and w, h replaced by those of ``first``."""
    c = boxes[:, :2] + boxes[:, 2:] / 2
    size = np.broadcast_to(np.asarray(first[2:], np.float64), c.shape)
    return np.concatenate([c - size / 2, size], axis=1)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequences", nargs="+", metavar="DIR",
                        default=[str(DATA / "tracking"), str(DATA / "train")])
    parser.add_argument("--names", nargs="+", metavar="NAME", help="only these sequences")
    parser.add_argument("--variant", action="append", dest="variants",
                        type=lambda text: tracker_variants.parse(text, vote.TRACKER, VARIANTS),
                        metavar="NAME[:KEY=VALUE,...]",
                        help="vote parameters to run (repeat; default: every one of VARIANTS)")
    parser.add_argument("--json", metavar="FILE", help="also write every number here")
    args = parser.parse_args(argv)
    variants = dict(args.variants or VARIANTS.items())

    try:
        seqs = sequences.find_sequences(args.sequences, names=args.names or None)
    except sequences.SequenceError as error:
        parser.error(str(error))
    frames = [sequences.load_frames(s) for s in seqs]
    gts = [np.asarray(s.boxes, np.float64) for s in seqs]
    names = [s.name for s in seqs]
    print(f"{len(seqs)} sequences, {sum(len(f) for f in frames)} frames; variants "
          f"{', '.join(variants)}", file=sys.stderr)

    rows = {}
    truth = {n: gt.copy() for n, gt in zip(names, gts)}
    for n, gt in zip(names, gts):  # the true centers, the first box's size
        truth[n] = frozen(np.where(np.isfinite(gt), gt, gt[0]), gt[0])
    for name, overrides in variants.items():
        config, params = tracker_variants.setup(overrides, vote.TRACKER)
        start = time.perf_counter()
        boxes = jvtrack.track_many(frames, [g[0] for g in gts], method="vote", config=config,
                                   params=params)
        seconds = time.perf_counter() - start
        rows[name] = {}
        for n, b, gt in zip(names, boxes, gts):
            b = np.asarray(b, np.float64)
            rows[name][n] = dict(
                auc=float(evaluation.sequence_metrics(b, gt).auc),
                size=size_error(b, gt),
                bias=size_bias(b, gt),
                frozen_auc=float(evaluation.sequence_metrics(frozen(b, gt[0]), gt).auc),
                frozen_size=size_error(frozen(b, gt[0]), gt),
                true_first_auc=float(evaluation.sequence_metrics(truth[n], gt).auc),
            )
        print(f"{name}: {overrides or 'defaults'}; {seconds:.0f} s (compilation included)",
              file=sys.stderr)

    first = next(iter(variants))
    print("\nper sequence: AUC (frozen: own centers, first size | true+first: true centers, "
          "first size) and size error mean |log(area / true area)| (frozen: the first box's)")
    head = f"{'sequence':<19}{'variant':<14}{'AUC':>7}{'frozen':>8}{'true+first':>11}" \
           f"{'size err':>10}{'frozen':>8}{'ratio':>7}{'bias':>7}"
    print(head)
    print("-" * len(head))
    for n in names:
        for v in variants:
            r = rows[v][n]
            print(f"{n:<19}{v:<14}{r['auc']:>7.3f}{r['frozen_auc']:>8.3f}"
                  f"{r['true_first_auc']:>11.3f}{r['size']:>10.3f}{r['frozen_size']:>8.3f}"
                  f"{r['size'] / r['frozen_size']:>7.2f}{r['bias']:>+7.2f}")
    scale = [n for n in names if n in SCALE]
    first_folder = {s.name for s in sequences.find_sequences(args.sequences[0])}
    six = [n for n in names if n in first_folder]
    print(f"\nmeans: scale = {', '.join(scale) or '-'}; all = {len(names)} sequences; six = "
          f"the first folder's {len(six)}; "
          f"up / down: sequences whose AUC moves by more than {MARGIN} against {first!r}")
    head = f"{'variant':<14}{'AUC scale':>10}{'AUC all':>9}{'size scale':>11}{'frozen':>8}" \
           f"{'ratio':>7}{'size all':>9}{'frozen':>8}{'AUC six':>8}{'up':>4}{'down':>5}"
    print(head)
    print("-" * len(head))
    mean = lambda v, key, which: float(np.mean([rows[v][n][key] for n in which])) if which \
        else float("nan")
    for v in variants:
        d = np.array([rows[v][n]["auc"] - rows[first][n]["auc"] for n in names])
        print(f"{v:<14}{mean(v, 'auc', scale):>10.3f}{mean(v, 'auc', names):>9.3f}"
              f"{mean(v, 'size', scale):>11.3f}{mean(v, 'frozen_size', scale):>8.3f}"
              f"{mean(v, 'size', scale) / mean(v, 'frozen_size', scale):>7.2f}"
              f"{mean(v, 'size', names):>9.3f}{mean(v, 'frozen_size', names):>8.3f}"
              f"{mean(v, 'auc', six):>8.3f}"
              f"{int((d > MARGIN).sum()):>4}{int((d < -MARGIN).sum()):>5}")
    if args.json:
        Path(args.json).write_text(json.dumps({"variants": variants, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
