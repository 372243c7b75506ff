"""Training of the Siamese head (:mod:`jvtrack.networks.siamese`) on cached exemplar / search
pairs (:mod:`~jvtrack.training.pairs`), with the optimizer loop of :mod:`~jvtrack.training.loop`.

``train(data, out)`` writes into ``out``: ``cache/{train,val}.npz`` (the pairs' frozen maps),
``checkpoint.npz`` (resumable), ``siamese.npz`` (the head's weights, readable by
:func:`jvtrack.trackers.concept.load_weights`), ``history.json`` and ``loss.png``. The
sequences are split as for the regression localizer (:func:`jvtrack.training.dataset.split`):
every fourth one held back for validation.

Loss: SiamFC's balanced logistic loss on the response map
(:func:`jvtrack.networks.siamese.logistic_loss`), averaged over a batch drawn with
replacement. Validation: the mean distance (window fractions) between the true center and the
response's peak as the tracker finds it (:func:`jvtrack.networks.correlation.peak`, SiamFC's
cosine window), beside that of the untrained head (the correlation localizer) on the same
pairs; the weights written are those of the lowest validation distance.
"""
from __future__ import annotations

import dataclasses
import functools
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jvtrack.networks import correlation, siamese
from jvtrack.networks import weights as weight_files
from jvtrack.trackers import concept
from jvtrack.training import dataset, loop, pairs

WEIGHTS_NAME = "siamese.npz"


@dataclasses.dataclass(frozen=True)
class SiameseSettings:
    """Everything that decides a Siamese training run's result."""

    # few steps, validated often: the validation peak error is lowest early (after 50 steps of
    # 3e-4 it was 0.096 against the untrained 0.113) and rises as the head fits the training
    # sequences (1,500 steps of 1e-3: 0.115-0.119, worse than untrained)
    steps: int = 400
    batch: int = 32
    learning_rate: float = 3e-4
    weight_decay: float = 1e-4
    seed: int = 0
    per_frame: int = 2  # search windows per exemplar frame
    max_gap: int = 100  # frames between exemplar and search frame, at most (SiamFC's T)
    b_shift: float = 0.2  # Laplace scale of the search box's shift (box sides)
    b_scale: float = 0.1  # Laplace scale of its size change
    gray_fraction: float = 0.25  # share of gray search windows
    val_every: int = 25  # steps between validations (and checkpoints)

    def __post_init__(self):
        if self.steps < 1 or self.batch < 1 or self.val_every < 1 or self.per_frame < 1 \
                or self.max_gap < 1 or not self.learning_rate > 0:
            raise ValueError(f"SiameseSettings: invalid {self}")


def batch_loss(params, data: pairs.Pairs, index):
    """Mean logistic loss () of the pairs ``index`` (B,) of ``data`` (device arrays)."""
    exemplar = data.exemplar[data.target[index]].astype(jnp.float32)
    search = data.search[index].astype(jnp.float32)

    def one(x, z, c):
        return siamese.logistic_loss(params, siamese.response(params, x, z), c)

    return jax.vmap(one)(search, exemplar, data.center[index]).mean()


@functools.partial(jax.jit, static_argnames=("optimizer", "batch"))
def train_step(params, opt_state, key, *, data, optimizer, batch):
    """One optax step on a batch of ``batch`` pairs drawn with ``key``: ``(params, opt_state,
    loss)``."""
    index = jax.random.randint(key, (batch,), 0, data.center.shape[0])
    loss, grads = jax.value_and_grad(batch_loss)(params, data, index)
    updates, opt_state = optimizer.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state, loss


@jax.jit
def _center_errors(params, data: pairs.Pairs, index, window_influence):
    """Distances (B,) between the true centers and the peaks of the pairs ``index``."""
    exemplar = data.exemplar[data.target[index]].astype(jnp.float32)
    search = data.search[index].astype(jnp.float32)

    def one(x, z, c):
        resp = siamese.response(params, x, z)
        return jnp.linalg.norm(correlation.peak(resp, window_influence=window_influence) - c)

    return jax.vmap(one)(search, exemplar, data.center[index])


def evaluate(params, data: pairs.Pairs, *, batch: int = 64) -> float:
    """Mean peak-to-center distance (window fractions) over all pairs of ``data`` (device
    arrays), the peak found as the tracker finds it (the default cosine window)."""
    influence = concept.default_params().window_influence
    n = data.center.shape[0]
    errors = []
    for start in range(0, n, batch):
        index = jnp.arange(start, start + batch) % n
        errors.append(np.asarray(_center_errors(params, data, index, influence))
                      [:min(batch, n - start)])
    return float(np.concatenate(errors).mean())


def train(data, out, *, settings: SiameseSettings = SiameseSettings(), config=concept.DEFAULT,
          backbone=None, progress: bool = True) -> loop.TrainResult:
    """Train the Siamese head on the sequences under ``data``; write the files listed in the
    module docstring into ``out``.

    Raises:
      ValueError: ``data`` holds no annotated sequence (naming it).
    """
    start_time = time.perf_counter()
    parts = dataset.split(dataset.find_training_sequences(data))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    backbone = weight_files.load_backbone() if backbone is None else backbone
    key = jax.random.key(settings.seed)
    pair_settings = dict(per_frame=settings.per_frame, max_gap=settings.max_gap,
                         b_shift=settings.b_shift, b_scale=settings.b_scale,
                         gray_fraction=settings.gray_fraction, seed=settings.seed,
                         config=repr(config), kind="siamese")
    data_sets = {}
    for name, seqs, k in (("train", parts.train, 0), ("val", parts.val, 1)):
        if not seqs:
            continue
        make = functools.partial(
            pairs.build, seqs, jax.random.fold_in(key, k), backbone, config=config,
            per_frame=settings.per_frame, max_gap=settings.max_gap, b_shift=settings.b_shift,
            b_scale=settings.b_scale, gray_fraction=settings.gray_fraction,
            desc=f"{name} windows")
        host = dataset.cached(out / "cache" / f"{name}.npz",
                              {**pair_settings, "seqs": [s.name for s in seqs]}, make,
                              kind=pairs.Pairs)
        data_sets[name] = pairs.Pairs(*(jnp.asarray(x) for x in host))

    optimizer = loop.make_optimizer(settings)
    params = siamese.init(jax.random.fold_in(key, 2))
    digest = json.dumps({**dataclasses.asdict(settings), **pair_settings}, sort_keys=True)
    step_fn = functools.partial(train_step, data=data_sets["train"], optimizer=optimizer,
                                batch=settings.batch)
    if "val" in data_sets:
        untrained = evaluate(params, data_sets["val"])

        def validate(p):
            return evaluate(p, data_sets["val"]), untrained
    else:
        def validate(p):
            return None
    best, history = loop.optimize(
        params, optimizer.init(params), step_fn, validate, out, settings=settings,
        digest=digest, progress=progress, desc="train-localizer (siamese)",
        history={"train_sequences": [s.name for s in parts.train],
                 "val_sequences": [s.name for s in parts.val]})
    weights = out / WEIGHTS_NAME
    weight_files.save_tree(weights, best)
    (out / "history.json").write_text(json.dumps(history, indent=1))
    loop.plot_losses(history, out / "loss.png",
                     ylabel="logistic loss / validation peak error",
                     baseline="validation, untrained (correlation)")
    return loop.TrainResult(weights, history, time.perf_counter() - start_time)
