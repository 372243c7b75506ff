"""Where the concept tracker's time goes: milliseconds per frame per stage, and throughput.

    python benchmarks/concept_speed.py [--sequences DIR] [--repeats 50] [--rounds 3] [--json FILE]

Prints the median time (ms) of each stage of one step, each jitted on its own with the inputs
of a real frame (the first frame of each sequence in DIR, default ../shared/data/tracking):
the two window crops, the backbone (EfficientNet-Lite0 at the configured window size, its last
map and the correlation tower's map from one pass), the heat map, the configured correlating
localizer (the trained head's map where it reads one, response, peak and size change with the
heat map's center of mass; named "correlation localizer"), the trained regression
localizer (``ConceptConfig(localizer="regression")``: heat channel, search embedding, box
regression) and the concept update with the quality check; beside them the whole jitted step,
and the grouped convolution the backbone avoids (the same network with
``feature_group_count`` depthwise convolutions). Then the OTB AUC and tracking-only FPS of
:func:`jvtrack.track_timed` per sequence, and the aggregate FPS of :func:`jvtrack.track_many`
over all of them against a loop of :func:`jvtrack.track` over them, timed one right after the
other in each of ``--rounds`` rounds (benchmarks/throughput.py).
For the other trackers in the same run: ``python benchmarks/trackers.py``. ``--json FILE``
writes the same numbers with the run's context (``run_record``).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jvtrack import api, evaluation, sequences  # noqa: E402
from jvtrack.networks import (  # noqa: E402
    class_activation,  # noqa: E402
    efficientnet,
    localizer,
)
from jvtrack.trackers import concept  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
import run_record  # noqa: E402
import throughput  # noqa: E402


def median_ms(fn, *args, repeats: int) -> float:
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))


class _GroupedDepthwise(efficientnet.Depthwise):
    """A depthwise layer as an XLA grouped convolution (same parameters)."""

    @nn.compact
    def __call__(self, x):
        k, s, c = self.kernel_size, self.stride, x.shape[-1]
        kernel = self.param("kernel", jax.nn.initializers.zeros, (k, k, c))
        bias = self.param("bias", jax.nn.initializers.zeros, (c,))
        pads = (efficientnet.same_pads(x.shape[1], k, s), efficientnet.same_pads(x.shape[2], k, s))
        return jax.lax.conv_general_dilated(x, kernel[:, :, None, :], (s, s), pads,
                                            feature_group_count=c,
                                            dimension_numbers=("NHWC", "HWIO", "NHWC")) + bias


def _grouped_features(weights, rgb):
    """The backbone compiled with depthwise layers as grouped convolutions (comparison only):
    the blocks look ``Depthwise`` up in their module when traced."""
    original = efficientnet.Depthwise
    efficientnet.Depthwise = _GroupedDepthwise
    try:
        return jax.jit(efficientnet.features).lower(weights, rgb).compile()
    finally:
        efficientnet.Depthwise = original


def stages(frame, box, weights, repeats: int, config=concept.DEFAULT) -> dict:
    hw = jnp.asarray(frame.shape[:2], jnp.int32)
    params = concept.default_params()
    state = jax.jit(lambda f, b: concept.init(f, b, hw, config=config, params=params,
                                              weights=weights))(frame, box)
    wbox = concept.window_box(state.box, config)
    crop = jax.jit(lambda f, w: concept.window_crops(f, w, hw, config))
    big, small = crop(frame, wbox)
    backbone = jax.jit(efficientnet.features_and_mid)
    feats, mid = backbone(weights.backbone, big[None])
    win = concept.Window(feats[0], mid[0], small)
    feats = feats[0]
    heat = jax.jit(class_activation.heat_map)
    corr = jax.jit(lambda w, h, t: concept.correlated(
        w._replace(mid=concept.tower_map(w.mid, weights, config)), h, t, params, config))
    loc = jax.jit(lambda w, rgb, h, t: localizer.regress(
        w, t[None], localizer.embed(w, localizer.window_input(rgb, concept.heat_input(h))[None],
                                    weights.backbone)))
    fc = weights.backbone["fc"]["kernel"].T

    def update(feats, c, classes, rect):
        cur, _ = class_activation.target_concept(feats, fc[classes], rect)
        return class_activation.quality(feats, c, rect), 0.5 * c + 0.5 * cur

    rect = jnp.asarray(localizer.CENTERED, jnp.float32)
    step = jax.jit(lambda s, f: concept.step(s, f, hw, config=config, params=params,
                                             weights=weights))
    grouped = _grouped_features(weights.backbone, big[None])
    h = heat(feats, state.concept)
    return {
        "crops": median_ms(crop, frame, wbox, repeats=repeats),
        "backbone": median_ms(backbone, weights.backbone, big[None], repeats=repeats),
        "heat map": median_ms(heat, feats, state.concept, repeats=repeats),
        "correlation localizer": median_ms(corr, win, h, state.template, repeats=repeats),
        "regression localizer": median_ms(loc, weights.localizer, small, h, state.target,
                                          repeats=repeats),
        "concept update + quality": median_ms(jax.jit(update), feats, state.concept,
                                              state.classes, rect, repeats=repeats),
        "whole step": median_ms(step, state, frame, repeats=repeats),
        "backbone, grouped depthwise conv": median_ms(grouped, weights.backbone, big[None],
                                                      repeats=max(3, repeats // 5)),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequences", default=str(ROOT / ".." / "shared" / "data" / "tracking"))
    parser.add_argument("--repeats", type=int, default=50, help="timed calls per stage")
    parser.add_argument("--track-repeats", type=int, default=3, help="timed runs per sequence")
    parser.add_argument("--rounds", type=int, default=3,
                        help="rounds of a loop of track and one track_many call")
    parser.add_argument("--json", metavar="FILE", help="also write the numbers and the run here")
    args = parser.parse_args()
    run = run_record.start()
    seqs = sequences.find_sequences(args.sequences)
    frames = [sequences.load_frames(s) for s in seqs]
    weights = concept.load_weights()
    cfg = concept.DEFAULT
    print(f"concept tracker stages (ms per frame, median of {args.repeats}; backbone input "
          f"{cfg.backbone_size}x{cfg.backbone_size}, localizer {localizer.SIZE}x{localizer.SIZE}, "
          f"jax {jax.__version__}, {jax.devices()[0].platform})")
    rows = [stages(f[0], np.asarray(s.boxes[0], np.float32), weights, args.repeats)
            for s, f in zip(seqs[:1], frames[:1])]
    for name in rows[0]:
        print(f"  {name:34s} {np.mean([r[name] for r in rows]):7.2f} ms")
    total, count, aucs, tracked = 0.0, 0, [], {}
    for seq, f in zip(seqs, frames):
        timed = api.track_timed(f, seq.boxes[0], method="concept", repeats=args.track_repeats)
        auc = float(evaluation.sequence_metrics(timed.boxes, seq.boxes).auc)
        aucs.append(auc)
        tracked[seq.name] = {"auc": auc, "fps": timed.fps, "compile_s": timed.compile_s}
        print(f"  track {seq.name}: AUC {auc:.3f}, {timed.fps:.1f} FPS tracking only "
              f"({len(f) - 1} steps, compile {timed.compile_s:.0f} s)", flush=True)
        total += (len(f) - 1) / timed.fps
        count += len(f) - 1
    print(f"one by one: mean AUC {np.mean(aucs):.3f}, {count / total:.1f} FPS aggregate over "
          f"{len(seqs)} sequences")
    many = throughput.interleaved("concept", seqs, frames, rounds=args.rounds, vmapped=False)
    print(f"track_many ({many['track_many_threads']} threads), in {args.rounds} rounds each "
          "right after a loop of track over the sequences: "
          + ", ".join(f"{m:.1f} FPS against {o:.1f}" for m, o in
                      zip(many["track_many_fps"], many["one_by_one_fps"]))
          + f"; median {many['track_many_ratio']:.2f}x")
    if args.json:
        run.update(repeats=args.repeats, track_repeats=args.track_repeats,
                   backbone_size=cfg.backbone_size, stage_sequence=seqs[0].name)
        run_record.write(args.json, run, {
            "stages_ms": {name: float(np.mean([r[name] for r in rows])) for name in rows[0]},
            "sequences": tracked, "tracking_only_fps": count / total, **many})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
