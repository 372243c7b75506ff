"""``jvtrack train-localizer --data DIR --out DIR [--kind regression|siamese]``: train one of the
concept tracker's localizers.

``--kind regression`` (the default) trains the GOTURN-like regression network
(:mod:`jvtrack.training.loop`) and writes ``localizer.npz`` (use it with ``jvtrack track | eval |
sweep --method concept --localizer regression --weights OUT/localizer.npz``, or
``jvtrack.trackers.concept.load_weights(localizer_path=path)``). ``--kind siamese`` trains the
Siamese head on the frozen backbone's stride-16 maps (:mod:`jvtrack.training.siamese`) and writes
``siamese.npz`` (``--localizer siamese --weights OUT/siamese.npz``, or
``load_weights(siamese_path=path)``). To ship either, copy it to ``networks/weights/`` and record
its sha256 (:data:`jvtrack.trackers.concept.SIAMESE_SHA256`). Both also write ``loss.png``,
``history.json``, a resumable ``checkpoint.npz`` and the cached samples under ``cache/``;
running again with the same settings resumes from the checkpoint.
"""
from __future__ import annotations

import dataclasses

from jvtrack.cli import outputs
from jvtrack.training.loop import TrainSettings
from jvtrack.training.siamese import WEIGHTS_NAME, SiameseSettings

KINDS = {"regression": (TrainSettings, "localizer.npz"), "siamese": (SiameseSettings, WEIGHTS_NAME)}
LOGS = ("loss.png", "history.json", "checkpoint.npz")


def _defaults(name: str) -> str:
    return " / ".join(f"{kind} {getattr(settings(), name)}"
                      for kind, (settings, _) in KINDS.items())


def register(subparsers) -> None:
    """Add the ``train-localizer`` command to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "train-localizer", help="train one of the concept tracker's localization networks",
        description="Train a localization network of the concept tracker (method 'concept') on "
                    "annotated sequences, every fourth sequence held back for validation. "
                    "--kind regression: Laplace-shifted and scaled windows of frame pairs and "
                    "single frames (dissertation 6.6), the GOTURN-like box regression. --kind "
                    "siamese: exemplar / search pairs of one sequence, their frozen stride-16 "
                    "maps cached, the adjust head trained with a logistic loss on the response "
                    "map (SiamFC). Resumes from OUT/checkpoint.npz.")
    p.add_argument("--data", required=True,
                   help="folder of annotated sequences (e.g. ../shared/data/train)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--kind", choices=tuple(KINDS), default="regression",
                   help="which localizer (default: regression)")
    p.add_argument("--steps", type=int, default=None,
                   help=f"optimizer steps (default: {_defaults('steps')})")
    p.add_argument("--batch", type=int, default=None,
                   help=f"samples per step (default: {_defaults('batch')})")
    p.add_argument("--learning-rate", type=float, default=None,
                   help=f"peak Adam learning rate (default: {_defaults('learning_rate')})")
    p.add_argument("--per-frame", type=int, default=None,
                   help=f"samples per annotated frame (default: {_defaults('per_frame')})")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.set_defaults(func=run_train)


def run_train(args) -> int:
    """Run ``train-localizer`` from parsed arguments; returns the exit status (0)."""
    settings_type, weights_name = KINDS[args.kind]
    given = {"steps": args.steps, "batch": args.batch, "learning_rate": args.learning_rate,
             "per_frame": args.per_frame}
    for flag, name in (("--steps", "steps"), ("--batch", "batch"), ("--per-frame", "per_frame")):
        if given[name] is not None and given[name] < 1:
            raise ValueError(f"{flag} must be at least 1, got {given[name]}")
    if given["learning_rate"] is not None and not given["learning_rate"] > 0:
        raise ValueError(f"--learning-rate must be positive, got {args.learning_rate}")
    settings = dataclasses.replace(settings_type(), seed=args.seed,
                                   **{k: v for k, v in given.items() if v is not None})
    outputs.check_folder(args.out, names=(weights_name, *LOGS))
    if args.kind == "siamese":
        from jvtrack.training.siamese import train
    else:
        from jvtrack.training.loop import train
    result = train(args.data, args.out, settings=settings)
    h = result.history
    print(f"trained on {', '.join(h['train_sequences'])}; validation on "
          f"{', '.join(h['val_sequences']) or 'none'}")
    baseline = "untrained correlation" if args.kind == "siamese" else "box not moved"
    print(f"final training loss {h['loss'][-1]:.4f}" + (
        f", validation {h['val'][-1]:.4f}, best {min(h['val']):.4f} at step {h['best_step']} "
        f"({baseline}: {h['still']:.4f})" if h["val"] else ""))
    print(f"wrote {result.weights} in {result.seconds:.0f} s; track with it: --method concept "
          f"--localizer {args.kind} --weights {result.weights}")
    return 0
