"""Accuracy of a tracker on the six evaluation sequences with one compiled function.

    python benchmarks/concept_accuracy.py [METHOD] [LOCALIZER.npz] [--data DIR --only A,B]
        [--localizer correlation|regression] [--json FILE]

Every sequence's frames are zero-padded into the largest frame shape and tracked in 32-frame
chunks (``driver.init_state`` + ``driver.track_chunk``, the real ``image_hw`` per sequence), so
the tracker compiles once instead of once per frame shape; prints the OTB AUC and precision@20
per sequence and the mean AUC. METHOD defaults to ``concept``; LOCALIZER.npz replaces the
shipped localizer weights (e.g. a ``jvtrack train-localizer`` output). ``--data`` reads
another folder of sequences (e.g. ``../shared/data/train`` as a sanity check: the localizer was
trained on most of those) and ``--only`` keeps the named ones. ``--localizer`` picks the concept
tracker's localizer (``ConceptConfig.localizer``; default its default, ``correlation``).
``--json FILE`` writes the per-sequence scores with the run's context (``run_record``).
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jvtrack import evaluation, sequences  # noqa: E402
from jvtrack.trackers import concept, driver, get_tracker  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
import run_record  # noqa: E402

CHUNK = 32


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("method", nargs="?", default="concept")
    parser.add_argument("localizer", nargs="?", default=None, help="localizer weights (.npz)")
    parser.add_argument("--data", default=str(ROOT / ".." / "shared" / "data" / "tracking"))
    parser.add_argument("--only", default=None, help="comma-separated sequence names")
    parser.add_argument("--localizer", choices=concept.LOCALIZERS, default=None,
                        help="the concept tracker's localizer")
    parser.add_argument("--json", metavar="FILE", help="also write the scores and the run here")
    args = parser.parse_args()
    run = run_record.start()
    method, path = args.method, args.localizer
    six = sequences.find_sequences(args.data)
    if args.only:
        six = [s for s in six if s.name in args.only.split(",")]
    frames = [sequences.load_frames(s) for s in six]
    H, W = max(f.shape[1] for f in frames), max(f.shape[2] for f in frames)
    tracker = get_tracker(method)
    weights = None
    if tracker.load_weights is not None:
        weights = concept.load_weights(localizer_path=path) if path else tracker.load_weights()
    config = tracker.default_config
    if args.localizer:
        config = dataclasses.replace(config, localizer=args.localizer)
    kw = dict(config=config, params=tracker.default_params(), weights=weights)
    aucs, scores = [], {}
    start = time.perf_counter()
    for seq, f in zip(six, frames):
        hw = jnp.asarray(f.shape[1:3], jnp.int32)
        pad = np.zeros((len(f), H, W, 3), np.uint8)
        pad[:, : f.shape[1], : f.shape[2]] = f
        first = np.asarray(seq.boxes[0], np.float32)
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
        m = evaluation.sequence_metrics(np.concatenate(boxes), seq.boxes)
        aucs.append(float(m.auc))
        scores[seq.name] = {"auc": float(m.auc), "precision20": float(m.precision20)}
        print(f"{seq.name}: AUC {float(m.auc):.3f}, precision@20 {float(m.precision20):.3f} "
              f"({time.perf_counter() - start:.0f} s so far)", flush=True)
    print(f"{method}: mean AUC {np.mean(aucs):.3f} over {len(six)} sequences")
    if args.json:
        run.update(method=method, localizer=config.localizer if method == "concept" else None,
                   weights=path)
        run_record.write(args.json, run, {"sequences": scores, "mean_auc": float(np.mean(aucs))})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
