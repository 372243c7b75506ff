"""The localizers' optax training loop (:func:`optimize`: fixed seed, checkpoints it resumes from,
a validation value on held-back sequences, progress; :func:`plot_losses`), and the regression
localizer's training on cached samples (:func:`train`; the Siamese head's is
:mod:`jvtrack.training.siamese`).

``train(data, out)`` writes into ``out``: ``cache/{train,val}.npz`` (the samples, see
:mod:`~jvtrack.training.dataset`), ``checkpoint.npz`` (params, optimizer state, step and loss
history; a run started again with the same settings continues from it), ``localizer.npz`` (the
trained weights, readable by :func:`jvtrack.trackers.concept.load_weights`), ``history.json``
and ``loss.png``. Batches and flips depend only on the seed and the step number, so a resumed
run draws what an uninterrupted one would.

Loss: mean absolute error of the box corners ``[u0, v0, u1, v1]`` in search-window fractions
(GOTURN's L1). Each sample is flipped left-right with probability 1/2 (target, search, heat
maps and box together), and its search window is resampled around the true box with a motion
drawn afresh from the 6.6 distribution (the cached window's pixels and heat map, edges
replicated): with the windows cached, this is what keeps a step's samples new (without it the
validation loss rose from the first check on, above that of not moving the box). The weights
written are those of the lowest validation loss (checked every ``val_every`` steps).
"""
from __future__ import annotations

import dataclasses
import functools
import json
import time
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from tqdm import tqdm

from jvtrack.kernels import boxes, crops
from jvtrack.networks import localizer
from jvtrack.networks import weights as weight_files
from jvtrack.trackers import concept
from jvtrack.training import dataset, sampler


@dataclasses.dataclass(frozen=True)
class TrainSettings:
    """Everything that decides a training run's result."""

    steps: int = 2000
    batch: int = 32
    learning_rate: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0
    per_frame: int = 3  # samples per target frame
    max_gap: int = 10  # frames between target and search frame, at most
    static_fraction: float = 0.25  # samples whose search window is in the target's frame
    val_every: int = 250  # steps between validation losses (and checkpoints)

    def __post_init__(self):
        if self.steps < 1 or self.batch < 1 or self.val_every < 1 or self.per_frame < 1:
            raise ValueError(f"TrainSettings: invalid {self}")


class TrainResult(NamedTuple):
    weights: Path  # the trained localizer (.npz)
    # {"step", "loss" (mean training loss per val_every steps), "val_step", "val", "still" (the
    # unmoved box's validation loss), "best_step" (the weights written), the sequence names}
    history: dict
    seconds: float  # wall time of this call


def _inputs(rgb, heat, flip):
    """Localizer inputs (B, S, S, 4) of uint8 windows (B, S, S, 3) and raw heat maps (B, h, w),
    flipped left-right where ``flip`` (B,)."""
    x = jax.vmap(lambda r, h: localizer.window_input(r, concept.heat_input(h)))(rgb, heat)
    return jnp.where(flip[:, None, None, None], x[:, :, ::-1], x)


def _flip_rect(rect, flip):
    flipped = jnp.stack([1 - rect[:, 2], rect[:, 1], 1 - rect[:, 0], rect[:, 3]], axis=1)
    return jnp.where(flip[:, None], flipped, rect)


def _resampled(x, rect, motion):
    """One cached search input x (S, S, 4) with its true box ``rect`` (4,) resampled to a new
    window: twice the true box moved by ``motion`` (the 6.6 distribution drawn afresh), read
    from the cached window with its edge replicated beyond it. Returns ``(x', rect')``."""
    size = x.shape[0]
    true = jnp.concatenate([rect[:2], rect[2:] - rect[:2]]) * size  # window px
    wbox = boxes.scale(sampler.moved_box(true, motion), 2.0)
    moved, _ = crops.crop_resize(x, wbox, out_hw=(size, size))
    return moved, concept.to_fractions(true, wbox)


def loss_fn(params, backbone, data: dataset.Samples, index, flip, *, motions=None):
    """Mean L1 corner error of the samples ``index`` (B,) of ``data`` (device arrays); with
    ``motions`` (a batch of :class:`~jvtrack.training.sampler.Motion`) each search window is
    first resampled around its true box (:func:`_resampled`)."""
    t = data.target[index]
    target = _inputs(data.target_rgb[t], data.target_heat[t], flip)
    search = _inputs(data.search_rgb[index], data.search_heat[index], flip)
    rect = _flip_rect(data.rect[index], flip)
    if motions is not None:
        search, rect = jax.vmap(_resampled)(search, rect, motions)
    pred = localizer.apply(params, target, search, backbone)
    return jnp.abs(pred - rect).mean()


def make_optimizer(settings):
    """AdamW (``settings.learning_rate``, ``.weight_decay``) on a warm-up cosine schedule over
    ``settings.steps``, gradients clipped to global norm 1."""
    schedule = optax.warmup_cosine_decay_schedule(
        0.0, settings.learning_rate, min(200, settings.steps // 10 + 1), settings.steps,
        settings.learning_rate * 0.05)
    return optax.chain(optax.clip_by_global_norm(1.0),
                       optax.adamw(schedule, weight_decay=settings.weight_decay))


@functools.partial(jax.jit, static_argnames=("optimizer", "batch"))
def _train_step(params, opt_state, key, *, backbone, data, optimizer, batch):
    k_idx, k_flip, k_motion = jax.random.split(key, 3)
    index = jax.random.randint(k_idx, (batch,), 0, data.rect.shape[0])
    flip = jax.random.bernoulli(k_flip, 0.5, (batch,))
    motions = jax.vmap(sampler.sample_motion)(jax.random.split(k_motion, batch))
    loss, grads = jax.value_and_grad(loss_fn)(params, backbone, data, index, flip, motions=motions)
    updates, opt_state = optimizer.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state, loss


@jax.jit
def _batch_losses(params, backbone, data, index):
    """Per-sample L1 losses and those of the no-motion box (B,) each."""
    t = data.target[index]
    flip = jnp.zeros(index.shape, bool)
    pred = localizer.apply(params, _inputs(data.target_rgb[t], data.target_heat[t], flip),
                           _inputs(data.search_rgb[index], data.search_heat[index], flip),
                           backbone)
    truth = data.rect[index]
    still = jnp.abs(jnp.asarray(localizer.CENTERED) - truth).mean(axis=1)
    return jnp.abs(pred - truth).mean(axis=1), still


def evaluate(params, backbone, data: dataset.Samples, *, batch: int = 256) -> tuple[float, float]:
    """``(mean L1 of the localizer, mean L1 of the unmoved box)`` over all samples of ``data``
    (device arrays)."""
    n = data.rect.shape[0]
    losses, still = [], []
    for start in range(0, n, batch):
        index = jnp.arange(start, start + batch) % n
        a, b = _batch_losses(params, backbone, data, index)
        keep = min(batch, n - start)
        losses.append(np.asarray(a)[:keep])
        still.append(np.asarray(b)[:keep])
    return float(np.concatenate(losses).mean()), float(np.concatenate(still).mean())


def _save_checkpoint(path: Path, state, step, history, digest) -> None:
    """``state``: the pytree (params, optimizer state, best params) to resume from."""
    leaves = jax.tree.leaves(state)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, digest=digest, step=step, history=json.dumps(history),
             **{f"leaf_{i}": np.asarray(x) for i, x in enumerate(leaves)})
    tmp.replace(path)


def _load_checkpoint(path: Path, like, digest):
    """``(state, step, history)`` from ``path`` (``state`` shaped like ``like``), or None when
    absent or made with other settings."""
    if not path.is_file():
        return None
    with np.load(path) as data:
        if str(data["digest"]) != digest:
            return None
        leaves, treedef = jax.tree.flatten(like)
        stored = [jnp.asarray(data[f"leaf_{i}"]) for i in range(len(leaves))]
        return (jax.tree.unflatten(treedef, stored), int(data["step"]),
                json.loads(str(data["history"])))


def plot_losses(history: dict, path, *, ylabel="L1 corner error (window fractions)",
                baseline="validation, box not moved") -> None:
    """Training and validation loss curves (and the baseline's validation loss, ``history
    ["still"]``, labelled ``baseline``) to a PNG."""
    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(history["step"], history["loss"], label="training (mean over the interval)")
    if history["val"]:
        ax.plot(history["val_step"], history["val"], "o-", label="validation")
        ax.axhline(history["still"], color="gray", ls="--", label=baseline)
    ax.set_xlabel("step")
    ax.set_ylabel(ylabel)
    ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def optimize(params, opt_state, train_step, validate, out, *, settings, digest: str,
             history: dict, progress: bool = True, desc: str = "train-localizer"):
    """The optimizer loop shared by the localizers: ``settings.steps`` calls of
    ``train_step(params, opt_state, key) -> (params, opt_state, loss)`` (``key`` folded from
    ``settings.seed`` and the step number, so a resumed run draws what an uninterrupted one
    would), every ``settings.val_every`` steps the mean training loss, ``validate(params) ->
    (val, baseline)`` (or None: no validation set) and a checkpoint ``out/checkpoint.npz``
    (resumed from when its ``digest`` matches). ``history`` holds the run's other entries.
    Returns ``(best params (lowest validation value), history)``."""
    history = {"step": [], "loss": [], "val_step": [], "val": [], "still": None,
               "best_step": 0, **history}
    best, step = params, 0
    ckpt = Path(out) / "checkpoint.npz"
    resumed = _load_checkpoint(ckpt, (params, opt_state, best), digest)
    if resumed is not None:
        (params, opt_state, best), step, history = resumed
    bar = tqdm(total=settings.steps, initial=step, desc=desc, unit="step",
               disable=not progress)
    running = []
    step_key = jax.random.fold_in(jax.random.key(settings.seed), 3)
    while step < settings.steps:
        params, opt_state, loss = train_step(params, opt_state,
                                             jax.random.fold_in(step_key, step))
        step += 1
        running.append(loss)
        if step % settings.val_every == 0 or step == settings.steps:
            history["step"].append(step)
            history["loss"].append(float(np.mean(np.asarray(running))))
            running = []
            checked = validate(params)
            if checked is not None:
                history["val_step"].append(step)
                history["val"].append(checked[0])
                history["still"] = checked[1]
                if checked[0] <= min(history["val"]):
                    best, history["best_step"] = params, step
            else:
                best, history["best_step"] = params, step
            bar.set_postfix(loss=f"{history['loss'][-1]:.4f}",
                            val=f"{history['val'][-1]:.4f}" if history["val"] else "-")
            _save_checkpoint(ckpt, (params, opt_state, best), step, history, digest)
        elif step % 10 == 0:
            bar.set_postfix(loss=f"{float(loss):.4f}")
        bar.update(1)
    bar.close()
    return best, history


def train(data, out, *, settings: TrainSettings = TrainSettings(), config=concept.DEFAULT,
          backbone=None, progress: bool = True) -> TrainResult:
    """Train the localizer on the sequences under ``data``; write the files listed in the module
    docstring into ``out``.

    Raises:
      ValueError: ``data`` holds no annotated sequence (naming it).
    """
    start_time = time.perf_counter()
    seqs = dataset.find_training_sequences(data)
    parts = dataset.split(seqs)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    backbone = weight_files.load_backbone() if backbone is None else backbone
    key = jax.random.key(settings.seed)
    sample_settings = dict(per_frame=settings.per_frame, max_gap=settings.max_gap,
                           static_fraction=settings.static_fraction, seed=settings.seed,
                           config=repr(config))
    samples = {}
    for name, seqs_part, k in (("train", parts.train, 0), ("val", parts.val, 1)):
        if not seqs_part:
            continue
        names = [s.name for s in seqs_part]
        make = functools.partial(dataset.build, seqs_part, jax.random.fold_in(key, k), backbone,
                                 config=config, per_frame=settings.per_frame,
                                 max_gap=settings.max_gap,
                                 static_fraction=settings.static_fraction, desc=f"{name} windows")
        host = dataset.cached(out / "cache" / f"{name}.npz", {**sample_settings, "seqs": names},
                              make)
        samples[name] = dataset.Samples(*(jnp.asarray(x) for x in host))

    optimizer = make_optimizer(settings)
    params = localizer.init(jax.random.fold_in(key, 2))
    digest = json.dumps({**dataclasses.asdict(settings), **sample_settings}, sort_keys=True)
    step_fn = functools.partial(_train_step, backbone=backbone, data=samples["train"],
                                optimizer=optimizer, batch=settings.batch)
    validate = (lambda p: evaluate(p, backbone, samples["val"])) if "val" in samples \
        else (lambda p: None)
    best, history = optimize(
        params, optimizer.init(params), step_fn, validate, out, settings=settings,
        digest=digest, progress=progress,
        history={"train_sequences": [s.name for s in parts.train],
                 "val_sequences": [s.name for s in parts.val]})
    weights = out / "localizer.npz"
    weight_files.save_tree(weights, best)
    (out / "history.json").write_text(json.dumps(history, indent=1))
    plot_losses(history, out / "loss.png")
    return TrainResult(weights, history, time.perf_counter() - start_time)
