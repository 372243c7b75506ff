"""``jvtrack train-localizer --data DIR --out DIR``: train the concept tracker's localizer.

Writes into ``--out`` the trained weights ``localizer.npz`` (use them with ``jvtrack track |
eval | sweep --method concept --localizer regression --weights OUT/localizer.npz``, or
``jvtrack.trackers.concept.load_weights(localizer_path=path)``, or copy them to
``networks/weights/localizer.npz`` to ship them), ``loss.png``, ``history.json``, a resumable
``checkpoint.npz`` and the cached samples under ``cache/`` (see
:mod:`jvtrack.training.loop`). Running it again with the same settings resumes from the
checkpoint.
"""
from __future__ import annotations

import dataclasses

from jvtrack.cli import outputs
from jvtrack.training.loop import TrainSettings

OUT_FILES = ("localizer.npz", "loss.png", "history.json", "checkpoint.npz")


def register(subparsers) -> None:
    """Add the ``train-localizer`` command to an ``argparse`` subparsers object."""
    d = TrainSettings()
    p = subparsers.add_parser(
        "train-localizer", help="train the concept tracker's localization network",
        description="Train the Siamese localization network of the concept tracker (method "
                    "'concept') on annotated sequences: Laplace-shifted and scaled windows of "
                    "frame pairs and single frames (dissertation 6.6), every fourth sequence "
                    "held back for the validation loss. Resumes from OUT/checkpoint.npz.")
    p.add_argument("--data", required=True,
                   help="folder of annotated sequences (e.g. ../shared/data/train)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--steps", type=int, default=d.steps,
                   help=f"optimizer steps (default: {d.steps})")
    p.add_argument("--batch", type=int, default=d.batch,
                   help=f"samples per step (default: {d.batch})")
    p.add_argument("--learning-rate", type=float, default=d.learning_rate,
                   help=f"peak Adam learning rate (default: {d.learning_rate})")
    p.add_argument("--per-frame", type=int, default=d.per_frame,
                   help=f"samples per annotated frame (default: {d.per_frame})")
    p.add_argument("--seed", type=int, default=d.seed, help=f"random seed (default: {d.seed})")
    p.set_defaults(func=run_train)


def run_train(args) -> int:
    """Run ``train-localizer`` from parsed arguments; returns the exit status (0)."""
    from jvtrack.training.loop import train

    for flag, value in (("--steps", args.steps), ("--batch", args.batch),
                        ("--per-frame", args.per_frame)):
        if value < 1:
            raise ValueError(f"{flag} must be at least 1, got {value}")
    if not args.learning_rate > 0:
        raise ValueError(f"--learning-rate must be positive, got {args.learning_rate}")
    settings = dataclasses.replace(TrainSettings(), steps=args.steps, batch=args.batch,
                                   learning_rate=args.learning_rate, per_frame=args.per_frame,
                                   seed=args.seed)
    outputs.check_folder(args.out, names=OUT_FILES)
    result = train(args.data, args.out, settings=settings)
    h = result.history
    print(f"trained on {', '.join(h['train_sequences'])}; validation on "
          f"{', '.join(h['val_sequences']) or 'none'}")
    print(f"final training loss {h['loss'][-1]:.4f}" + (
        f", validation loss {h['val'][-1]:.4f} (box not moved: {h['still']:.4f})"
        if h["val"] else ""))
    print(f"wrote {result.weights} in {result.seconds:.0f} s; track with it: --method concept "
          f"--localizer regression --weights {result.weights}")
    return 0
