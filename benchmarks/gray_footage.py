"""OPE AUC of the vote (and color) trackers on the shared sequences and on their gray versions,
before and after a change (decision record 36).

    python benchmarks/gray_footage.py save DIR [--methods color vote] [--names A B] [--frames N]
    python benchmarks/gray_footage.py compare BEFORE AFTER
    python benchmarks/gray_footage.py speed --before PYTHON --after PYTHON [--repeats 3]

``save`` tracks every sequence under ``../shared/data/tracking`` and ``../shared/data/train``
(``--names`` picks some, ``--frames`` keeps the first N frames) with each method at its default
settings, once on the original frames and once on their gray version (each frame through
``cv2.COLOR_RGB2GRAY`` and back to three channels, the same ground truth), with the jvtrack
that the running Python imports (frames zero-padded to one of two shapes and tracked in fixed
chunks, so that a run compiles each method twice: :func:`track_padded`), and writes
``DIR/<version>/<method>/<sequence>.npy`` (T, 4) float32 boxes and ``DIR/<version>/auc.json``
(``version`` is ``orig`` or ``gray``), the layout of
``benchmarks/compare_boxes.py``, so that ``compare_boxes.py compare BEFORE/orig AFTER/orig``
checks which boxes stayed identical. It also writes ``DIR/fallback.json``: for each method and
sequence, whether the first frame chose the intensity and gradient descriptors (when the
tracker's state says so). ``compare`` prints the per-sequence AUC before and after of both
versions and the means. ``speed`` times each method on one sequence's frames in memory with two
interpreters (e.g. main's venv and this checkout's), alternating them ``--repeats`` times in this
one run, and prints the FPS of each and their ratio.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

VERSIONS = ("orig", "gray")


def gray_version(frames: np.ndarray) -> np.ndarray:
    """(T, H, W, 3) uint8 RGB -> each frame through ``jvtrack.sequences.gray_frame``."""
    from jvtrack import sequences

    return np.stack([sequences.gray_frame(frame) for frame in frames])


def _sequences(names, frames):
    from jvtrack import sequences, shared_data

    seqs = sequences.find_sequences([shared_data.path("tracking"), shared_data.path("train")])
    if names:
        seqs = [s for s in seqs if s.name in names]
    for seq in seqs:
        video = sequences.load_frames(seq)
        gt = np.asarray(seq.boxes, np.float32)
        if frames:
            video, gt = video[:frames], gt[:frames]
        yield seq.name, video, gt


BUCKETS = ((480, 640), (720, 1280))  # frames are zero-padded to the first that holds them
CHUNK = 32  # frames per compiled chunk


def _bucket(hw):
    for bucket in BUCKETS:
        if hw[0] <= bucket[0] and hw[1] <= bucket[1]:
            return bucket
    raise ValueError(f"no bucket holds frames of {hw}")


def track_padded(method, video, box):
    """(T, 4) float32 boxes of ``method`` (default settings) on ``video`` zero-padded to its
    :data:`BUCKETS` shape (the trackers' contract: frames may be padded beyond ``image_hw``),
    in chunks of :data:`CHUNK` frames: two compiled shapes per method instead of one per
    sequence. Also the state's ``gray`` flag (None when the state has none)."""
    import jax.numpy as jnp

    from jvtrack.trackers import driver, get_tracker

    tracker = get_tracker(method)
    options = dict(config=tracker.default_config, params=tracker.default_params())
    hw = video.shape[1:3]
    bh, bw = _bucket(hw)
    image_hw = jnp.asarray(hw, jnp.int32)
    first_frame = np.zeros((bh, bw, 3), np.uint8)
    first_frame[:hw[0], :hw[1]] = video[0]
    carry = driver.init_state(tracker, first_frame, jnp.asarray(box, jnp.float32), image_hw,
                              **options)
    gray = getattr(carry.state, "gray", None)
    out = [np.asarray(box, np.float32)[None]]
    for first in range(1, len(video), CHUNK):
        n = min(CHUNK, len(video) - first)
        # a fresh buffer per chunk: the device may read it in place while the next is filled
        buffer = np.zeros((CHUNK, bh, bw, 3), np.uint8)
        buffer[:n, :hw[0], :hw[1]] = video[first:first + n]
        carry, outs = driver.track_chunk(tracker, carry, buffer, jnp.int32(n),
                                         image_hw, **options)
        out.append(np.asarray(outs.box)[:n])
    return np.concatenate(out).astype(np.float32), None if gray is None else bool(gray)


def save(out: Path, methods, names, frames, versions=VERSIONS) -> None:
    import jvtrack
    from jvtrack import evaluation

    print(f"jvtrack from {Path(jvtrack.__file__).parent}", file=sys.stderr)
    aucs = {v: {m: {} for m in methods} for v in VERSIONS}
    fallback = {v: {m: {} for m in methods} for v in VERSIONS}
    for name, video, gt in _sequences(names, frames):
        for version in versions:
            clip = video if version == "orig" else gray_version(video)
            for method in methods:
                boxes, gray = track_padded(method, clip, gt[0])
                folder = out / version / method
                folder.mkdir(parents=True, exist_ok=True)
                np.save(folder / f"{name}.npy", boxes)
                auc = float(evaluation.sequence_metrics(boxes, gt).auc)
                aucs[version][method][name] = auc
                fallback[version][method][name] = gray
                print(f"  {version} {method} {name}: AUC {auc:.4f} gray-descriptors {gray}",
                      file=sys.stderr)
    for version in versions:
        (out / version / "auc.json").write_text(json.dumps(aucs[version], indent=1))
    (out / "fallback.json").write_text(json.dumps(fallback, indent=1))


def compare(before: Path, after: Path) -> None:
    fired = json.loads((after / "fallback.json").read_text())
    for version in VERSIONS:
        auc_b = json.loads((before / version / "auc.json").read_text())
        auc_a = json.loads((after / version / "auc.json").read_text())
        for method in auc_b:
            names = sorted(auc_b[method])
            print(f"{version} {method}:\n  {'sequence':20s} {'before':>7s} {'after':>7s} "
                  f"{'change':>7s}  fallback  boxes")
            same_count = 0
            for name in names:
                b = np.load(before / version / method / f"{name}.npy")
                a = np.load(after / version / method / f"{name}.npy")
                same = b.shape == a.shape and np.array_equal(b, a)
                same_count += same
                print(f"  {name:20s} {auc_b[method][name]:7.4f} {auc_a[method][name]:7.4f} "
                      f"{auc_a[method][name] - auc_b[method][name]:+7.4f}  "
                      f"{str(fired[version][method].get(name)):8s}  "
                      f"{'identical' if same else 'differ'}")
            mean_b = np.mean([auc_b[method][n] for n in names])
            mean_a = np.mean([auc_a[method][n] for n in names])
            print(f"  {'mean (' + str(len(names)) + ')':20s} {mean_b:7.4f} {mean_a:7.4f} "
                  f"{mean_a - mean_b:+7.4f}  {same_count}/{len(names)} identical")


_TIMER = """
import json, sys, numpy as np, jvtrack
from jvtrack import sequences, shared_data
seq = sequences.load_sequence(shared_data.path(*sys.argv[1].split('/')))
video = sequences.load_frames(seq)
out = {}
for method in sys.argv[2].split(','):
    timed = jvtrack.api.track_timed(video, seq.boxes[0], method=method, repeats=1)
    out[method] = timed.fps
print(json.dumps(out))
"""


def speed(before: str, after: str, sequence: str, methods, repeats: int) -> None:
    runs = {"before": [], "after": []}
    for _ in range(repeats):
        for side, python in (("before", before), ("after", after)):
            text = subprocess.run([python, "-c", _TIMER, sequence, ",".join(methods)],
                                  check=True, capture_output=True, text=True).stdout
            runs[side].append(json.loads(text.strip().splitlines()[-1]))
    print(f"{sequence}, frames in memory, {repeats} alternating runs (median FPS):")
    for method in methods:
        fb = float(np.median([r[method] for r in runs["before"]]))
        fa = float(np.median([r[method] for r in runs["after"]]))
        print(f"  {method:6s} before {fb:8.1f}  after {fa:8.1f}  after / before {fa / fb:.3f}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("save")
    p.add_argument("out", type=Path)
    p.add_argument("--methods", nargs="+", default=["vote", "color"])
    p.add_argument("--names", nargs="+")
    p.add_argument("--frames", type=int, default=0, help="first N frames only (0: all)")
    p.add_argument("--versions", nargs="+", default=list(VERSIONS), choices=VERSIONS)
    p = sub.add_parser("compare")
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path)
    p = sub.add_parser("speed")
    p.add_argument("--before", required=True, help="Python of the 'before' side")
    p.add_argument("--after", default=sys.executable, help="Python of the 'after' side")
    p.add_argument("--sequence", default="tracking/Girl", help="below ../shared/data")
    p.add_argument("--methods", nargs="+", default=["vote", "color"])
    p.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    if args.command == "save":
        save(args.out, args.methods, args.names, args.frames, args.versions)
    elif args.command == "compare":
        compare(args.before, args.after)
    else:
        speed(args.before, args.after, args.sequence, args.methods, args.repeats)


if __name__ == "__main__":
    main()
