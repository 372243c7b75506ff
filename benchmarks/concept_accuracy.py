"""Accuracy of a tracker on the six evaluation sequences with one compiled function.

    python benchmarks/concept_accuracy.py [METHOD] [LOCALIZER.npz] [--data DIR [DIR ...]]
        [--only A,B] [--gray add|only] [--localizer correlation|regression|siamese|fused [...]]
        [--json FILE]

Every sequence's frames are zero-padded into the largest frame shape and tracked in 32-frame chunks
(``driver.init_state`` + ``driver.track_chunk``, the real ``image_hw`` per sequence), so the tracker
compiles once instead of once per frame shape; prints the OTB AUC and precision@20 per sequence and
the mean AUC. METHOD defaults to ``concept``; LOCALIZER.npz replaces the shipped regression
localizer's weights (e.g. a ``jvtrack train-localizer`` output). ``--data`` reads other folders of
sequences (e.g. ``../shared/data/train``) and ``--only`` keeps the named ones; ``--gray add`` also
tracks each sequence's gray version (``NAME:gray``, :func:`jvtrack.sequences.gray_version`),
``--gray only`` those alone. ``--localizer`` picks the concept tracker's localizer
(``ConceptConfig.localizer``; default its default); several are run side by side in one process
(each compiled once before the clock starts, then all of them on a sequence before the next), and
their tracking-only frames per second are printed with the ratio to the first's; the means are also
given over the originals and over the gray versions. ``--json FILE`` writes the per-sequence scores
with the run's context (``run_record``).
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jvtrack import evaluation, sequences  # noqa: E402
from jvtrack.trackers import concept, driver, get_tracker  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
import run_record  # noqa: E402

CHUNK = 32


def _padded(f, H, W):
    pad = np.zeros((len(f), H, W, 3), np.uint8)
    pad[:, : f.shape[1], : f.shape[2]] = f
    return pad


def track_padded(tracker, pad, first, hw, kw):
    """Boxes (T, 4) of one zero-padded sequence (T, H, W, 3) tracked in chunks of CHUNK."""
    carry = driver.init_state(tracker, pad[0], first, hw, **kw)
    boxes = [first[None]]
    for i in range(1, len(pad), CHUNK):
        chunk = pad[i:i + CHUNK]
        real = len(chunk)
        if real < CHUNK:
            chunk = np.concatenate([chunk, np.zeros((CHUNK - real,) + chunk.shape[1:],
                                                    np.uint8)])
        carry, outs = driver.track_chunk(tracker, carry, chunk, real, hw, **kw)
        boxes.append(np.asarray(outs.box)[:real])
    return np.concatenate(boxes)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("method", nargs="?", default="concept")
    parser.add_argument("weights", nargs="?", default=None, metavar="LOCALIZER.npz",
                        help="regression localizer weights (.npz)")
    parser.add_argument("--data", nargs="+",
                        default=[str(ROOT / ".." / "shared" / "data" / "tracking")])
    parser.add_argument("--only", default=None, help="comma-separated sequence names")
    parser.add_argument("--gray", choices=("add", "only"),
                        help="also (add) or only (only) the gray versions, NAME:gray")
    parser.add_argument("--localizer", nargs="+", choices=concept.LOCALIZERS, default=None,
                        dest="localizers",
                        help="the concept tracker's localizer(s), run side by side")
    parser.add_argument("--json", metavar="FILE", help="also write the scores and the run here")
    args = parser.parse_args()
    run = run_record.start()
    method, path = args.method, args.weights
    seqs = [s for d in args.data for s in sequences.find_sequences(d)]
    if args.only:
        seqs = [s for s in seqs if s.name in args.only.split(",")]
    if args.gray == "only":
        seqs = [sequences.gray_version(s) for s in seqs]
    elif args.gray == "add":
        seqs = [v for s in seqs for v in (s, sequences.gray_version(s))]
    frames = [sequences.load_frames(s) for s in seqs]
    H, W = max(f.shape[1] for f in frames), max(f.shape[2] for f in frames)
    tracker = get_tracker(method)
    weights = None
    if tracker.load_weights is not None:
        weights = concept.load_weights(localizer_path=path) if path else tracker.load_weights()
    configs = [tracker.default_config]
    if args.localizers:
        configs = [dataclasses.replace(tracker.default_config, localizer=name)
                   for name in args.localizers]
    runs = {(c.localizer if method == "concept" else method):
            dict(config=c, params=tracker.default_params(), weights=weights) for c in configs}
    # compile each once (one chunk of the first sequence) before the clock starts
    hw0 = jnp.asarray(frames[0].shape[1:3], jnp.int32)
    for kw in runs.values():
        jax.block_until_ready(track_padded(tracker, _padded(frames[0][:2], H, W),
                                           np.asarray(seqs[0].boxes[0], np.float32), hw0, kw))
    scores = {label: {} for label in runs}
    seconds = dict.fromkeys(runs, 0.0)
    count = 0
    for seq, f in zip(seqs, frames):  # every localizer on a sequence before the next one
        hw = jnp.asarray(f.shape[1:3], jnp.int32)
        pad = _padded(f, H, W)
        count += len(pad) - 1
        for label, kw in runs.items():
            start = time.perf_counter()
            boxes = track_padded(tracker, pad, np.asarray(seq.boxes[0], np.float32), hw, kw)
            seconds[label] += time.perf_counter() - start
            m = evaluation.sequence_metrics(boxes, seq.boxes)
            scores[label][seq.name] = {"auc": float(m.auc), "precision20": float(m.precision20)}
        print(f"{seq.name}: " + "; ".join(
            f"{label} AUC {s[seq.name]['auc']:.3f} p@20 {s[seq.name]['precision20']:.3f}"
            for label, s in scores.items()), flush=True)
    names = [s.name for s in seqs]
    sets = {"all": names, "originals": [n for n in names if not n.endswith(sequences.GRAY_SUFFIX)],
            "gray": [n for n in names if n.endswith(sequences.GRAY_SUFFIX)]}
    results = {label: {"sequences": s, "fps": count / seconds[label],
                       "mean_auc": float(np.mean([s[n]["auc"] for n in names])),
                       "mean_auc_by_set": {k: float(np.mean([s[n]["auc"] for n in v]))
                                           for k, v in sets.items() if v}}
               for label, s in scores.items()}
    first = next(iter(results))
    for label, r in results.items():
        by_set = ", ".join(f"{k} {v:.3f}" for k, v in r["mean_auc_by_set"].items())
        print(f"{label}: mean AUC {r['mean_auc']:.3f} over {len(seqs)} sequences ({by_set}), "
              f"{r['fps']:.1f} FPS tracking only"
              + (f", {r['fps'] / results[first]['fps']:.2f}x {first} (same run, interleaved)"
                 if label != first else ""), flush=True)
    if args.json:
        run.update(method=method, weights=path, localizers=list(results), gray=args.gray)
        out = results[first] if len(results) == 1 else {"localizers": results}
        run_record.write(args.json, run, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
