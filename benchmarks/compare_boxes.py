"""Boxes and OPE AUC of jvtrack's trackers before and after a change, on the shared sequences.

    python benchmarks/compare_boxes.py save DIR [--package PATH] [--methods color vote]
        [--preset NAME]
    python benchmarks/compare_boxes.py compare BEFORE [AFTER] [--package PATH] [--preset NAME]

``save`` tracks every sequence under ``../shared/data/tracking`` and ``../shared/data/train``
(or ``--sequences``) with each method at its default settings (``--preset NAME``: the config
preset of that name in each method's module, e.g. ``PAPER``), with the jvtrack found first on
``sys.path`` (``--package PATH`` puts PATH first, e.g. a ``pip install --target`` copy of an
older commit), and writes ``DIR/<method>/<sequence>.npy`` (T, 4) float32 boxes and
``DIR/auc.json``. ``compare`` prints, per method and sequence, the AUC before and after and
whether the boxes are identical (``np.array_equal``), then the mean AUC of each; AFTER is a
saved folder, or, when left out, the importable jvtrack is run now.
"""
from __future__ import annotations

import argparse
import importlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
DEFAULT_SEQUENCES = [DATA / "tracking", DATA / "train"]


def save(out: Path, methods, paths, preset: str | None = None) -> None:
    """Track every sequence with every method (its ``preset`` config, or its default) and write
    the boxes and AUCs under ``out``."""
    import jvtrack
    from jvtrack import evaluation, sequences

    print(f"jvtrack from {Path(jvtrack.__file__).parent}", file=sys.stderr)
    configs = {m: getattr(importlib.import_module(f"jvtrack.trackers.{m}"), preset)
               if preset else None for m in methods}
    seqs = sequences.find_sequences(paths)
    aucs = {m: {} for m in methods}
    for seq in seqs:
        frames = sequences.load_frames(seq)
        for method in methods:
            boxes = np.asarray(jvtrack.track(frames, seq.boxes[0], method=method,
                                             config=configs[method]), np.float32)
            (out / method).mkdir(parents=True, exist_ok=True)
            np.save(out / method / f"{seq.name}.npy", boxes)
            auc = float(evaluation.sequence_metrics(boxes, seq.boxes).auc)
            aucs[method][seq.name] = auc
            print(f"  {method} {seq.name}: AUC {auc:.4f}", file=sys.stderr)
    (out / "auc.json").write_text(json.dumps(aucs, indent=1))


def compare(before: Path, after: Path) -> bool:
    """Print the per-sequence table; True when every sequence's boxes are identical."""
    auc_b = json.loads((before / "auc.json").read_text())
    auc_a = json.loads((after / "auc.json").read_text())
    all_same = True
    for method in auc_b:
        if method not in auc_a:
            print(f"{method}: not in {after}")
            all_same = False
            continue
        print(f"{method}:\n  {'sequence':20s} {'before':>7s} {'after':>7s}  boxes")
        names = sorted(auc_b[method])
        same_count = 0
        for name in names:
            b = np.load(before / method / f"{name}.npy")
            a = np.load(after / method / f"{name}.npy")
            same = b.shape == a.shape and np.array_equal(b, a)
            same_count += same
            if same:
                diff = "identical"
            elif b.shape == a.shape:
                diff = f"differ (max {np.nanmax(np.abs(b - a)):.3g} px)"
            else:
                diff = f"shapes differ {b.shape} {a.shape}"
            print(f"  {name:20s} {auc_b[method][name]:7.4f} {auc_a[method][name]:7.4f}  {diff}")
        mean_b = np.mean([auc_b[method][n] for n in names])
        mean_a = np.mean([auc_a[method][n] for n in names])
        print(f"  {'mean (' + str(len(names)) + ')':20s} {mean_b:7.4f} {mean_a:7.4f}  "
              f"{same_count}/{len(names)} identical")
        all_same &= same_count == len(names)
    return all_same


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p_save = sub.add_parser("save", help="track and save boxes + AUCs")
    p_save.add_argument("out", type=Path)
    p_cmp = sub.add_parser("compare", help="compare saved boxes with another save or a run now")
    p_cmp.add_argument("before", type=Path)
    p_cmp.add_argument("after", type=Path, nargs="?")
    for p in (p_save, p_cmp):
        p.add_argument("--package", type=Path, help="put this folder first on sys.path")
        p.add_argument("--methods", nargs="+", default=["color", "vote"])
        p.add_argument("--sequences", nargs="+", type=Path, default=DEFAULT_SEQUENCES)
        p.add_argument("--preset", help="each method's config preset of this name (PAPER)")
    args = parser.parse_args(argv)
    if args.package is not None:
        sys.path.insert(0, str(args.package.resolve()))
    if args.command == "save":
        save(args.out, args.methods, args.sequences, args.preset)
        return 0
    if args.after is not None:
        return 0 if compare(args.before, args.after) else 1
    with tempfile.TemporaryDirectory() as tmp:
        save(Path(tmp), args.methods, args.sequences, args.preset)
        return 0 if compare(args.before, Path(tmp)) else 1


if __name__ == "__main__":
    sys.exit(main())
