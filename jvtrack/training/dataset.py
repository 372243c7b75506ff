"""Training samples for the localizer: windows and heat maps computed once, cached on disk.

A sample is what :func:`jvtrack.trackers.concept.step` feeds the localizer: the target window
(twice the true box of the target frame: its localizer RGB and its concept's heat map) and a
search window (twice a box moved by :mod:`~jvtrack.training.sampler` around the true box of the
search frame: RGB and the heat map of the *target frame's* concept on it), and the truth: the
search frame's box in search-window fractions. The backbone runs once per window here, with the
tracker's own functions (:func:`~jvtrack.trackers.concept.observe`,
:func:`~jvtrack.trackers.concept.first_concept`), so training sees exactly what tracking sees;
the training steps then only run the small localizer.
"""
from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from jvtrack import sequences
from jvtrack.kernels import boxes as boxes_lib
from jvtrack.networks import class_activation, efficientnet
from jvtrack.trackers import concept
from jvtrack.training import sampler


class Samples(NamedTuple):
    """Training samples (numpy, host memory)."""

    target_rgb: np.ndarray  # (F, S, S, 3) uint8 target windows, one per target frame
    target_heat: np.ndarray  # (F, h, w) float32 their concepts' heat maps
    search_rgb: np.ndarray  # (N, S, S, 3) uint8 search windows
    search_heat: np.ndarray  # (N, h, w) float32 heat maps of the target's concept on them
    rect: np.ndarray  # (N, 4) float32 true box [u0, v0, u1, v1] in search-window fractions
    target: np.ndarray  # (N,) int32 index into target_rgb / target_heat


class Split(NamedTuple):
    train: list  # list[sequences.Sequence]
    val: list


def find_training_sequences(data) -> list:
    """The annotated sequences under ``data``.

    Raises:
      ValueError: ``data`` is missing or holds no annotated sequence (naming it).
    """
    try:
        return sequences.find_sequences(data)
    except sequences.SequenceError as e:
        raise ValueError(f"training data: {e}") from None


def split(seqs) -> Split:
    """Hold back every fourth sequence (by name, from the third) for validation; with one
    sequence there is no validation set."""
    seqs = sorted(seqs, key=lambda s: s.name)
    val = seqs[2::4] if len(seqs) >= 3 else seqs[1:]
    names = {s.name for s in val}
    return Split([s for s in seqs if s.name not in names], val)


@functools.partial(jax.jit, static_argnames="config")
def _crops(frames, wboxes, image_hw, *, config):
    """Backbone (B, S, S, 3) and localizer (B, SIZE, SIZE, 3) crops of windows (B, 4) of frames
    (B, H, W, 3); compiled once per frame size, apart from the backbone (compiled once)."""
    return jax.vmap(lambda f, w: concept.window_crops(f, w, image_hw, config))(frames, wboxes)


@functools.partial(jax.jit, static_argnames="config")
def _targets(backbone, big, small, *, config):
    """Target windows: localizer RGB (B, SIZE, SIZE, 3) uint8, concept heat maps (B, h, w) and
    concepts (B, 1280) of the crops (B, S, S, 3) around true boxes."""
    feats = efficientnet.features(backbone, big)

    def one(f, rgb):
        c, _ = concept.first_concept(f, backbone, config)
        return _rgb8(rgb), class_activation.heat_map(f, c), c

    return jax.vmap(one)(feats, small)


@jax.jit
def _searches(backbone, big, small, concepts):
    """Search windows: RGB (B, SIZE, SIZE, 3) uint8 and heat maps (B, h, w) of the target
    concepts (B, 1280) on the crops (B, S, S, 3)."""
    feats = efficientnet.features(backbone, big)
    return _rgb8(small), jax.vmap(class_activation.heat_map)(feats, concepts)


@jax.jit
def _search_boxes(boxes, keys, context):
    """Search windows (B, 4) around true boxes (B, 4) moved by sampled motions, and the true
    boxes in their fractions (B, 4)."""
    def one(box, key):
        wbox = boxes_lib.scale(sampler.moved_box(box, sampler.sample_motion(key)), context)
        return wbox, concept.to_fractions(box, wbox)

    return jax.vmap(one)(boxes, keys)


def _rgb8(rgb):
    return jnp.clip(jnp.round(rgb), 0, 255).astype(jnp.uint8)


def valid_boxes(boxes) -> np.ndarray:
    """(N,) bool: the rows of boxes (N, 4) that are finite with both sides at least 1 px."""
    return np.isfinite(boxes).all(axis=1) & (boxes[:, 2] >= 1) & (boxes[:, 3] >= 1)


def index_batches(n: int, size: int):
    """Index batches of exactly ``size`` (the last one padded by repeating index n - 1, so one
    compiled function serves every batch) and the count of real entries in each."""
    return [(np.minimum(np.arange(i, i + size), n - 1), min(size, n - i))
            for i in range(0, n, size)]


class SequencePairs(NamedTuple):
    """One sequence's frames with a target and frame pairs drawn among them."""

    frames: np.ndarray  # (K, H, W, 3) uint8 the frames with a valid box
    boxes: np.ndarray  # (K, 4) float32 their boxes
    image_hw: jax.Array  # (2,) int32 the frame size
    first: np.ndarray  # (M,) int the pairs' target (exemplar) frames, indices into ``frames``
    second: np.ndarray  # (M,) int their search frames


def sequence_pairs(seqs, key, *, per_frame, max_gap, static_fraction):
    """Yield a :class:`SequencePairs` per sequence, loading one sequence's frames at a time;
    the pairs (:func:`~jvtrack.training.sampler.frame_pairs`) come from a numpy generator
    seeded from ``key`` folded with the sequence's index."""
    for index, seq in enumerate(seqs):
        frames = sequences.load_frames(seq)
        keep = np.flatnonzero(valid_boxes(seq.boxes))
        seed = int(jax.random.randint(jax.random.fold_in(key, index), (), 0, 2**31 - 1))
        first, second = sampler.frame_pairs(np.random.default_rng(seed), len(keep),
                                            per_frame=per_frame, max_gap=max_gap,
                                            static_fraction=static_fraction)
        pairs = SequencePairs(frames[keep], seq.boxes[keep].astype(np.float32),
                              jnp.asarray(frames.shape[1:3], jnp.int32), first, second)
        del frames
        yield pairs
        del pairs  # the caller drops its frames too: one sequence's frames in memory


def build(seqs, key, backbone, *, config=concept.DEFAULT, per_frame: int = 3, max_gap: int = 10,
          static_fraction: float = 0.25, batch: int = 4, desc: str = "samples") -> Samples:
    """Samples of the sequences (see the module docstring), sequence by sequence (only one
    sequence's frames are held in memory).

    Args:
      seqs: :class:`jvtrack.sequences.Sequence` list; frames without a valid box are skipped.
      key: PRNG key of the motions; the frame pairs use a numpy generator seeded from it.
      backbone: EfficientNet-Lite0 params.
      per_frame, max_gap, static_fraction: see :func:`~jvtrack.training.sampler.frame_pairs`.
    """
    parts = []
    offset = 0
    total = sum(int(valid_boxes(s.boxes).sum()) * (per_frame + 1) for s in seqs)
    bar = tqdm(total=total, desc=desc, unit="window", leave=False)
    for index, (kept, gt, hw, t_idx, s_idx) in enumerate(sequence_pairs(
            seqs, key, per_frame=per_frame, max_gap=max_gap, static_fraction=static_fraction)):
        t_rgb, t_heat, t_concept = [], [], []
        for b, real in index_batches(len(gt), batch):
            wboxes = jax.vmap(lambda x: concept.window_box(x, config))(gt[b])
            big, small = _crops(kept[b], wboxes, hw, config=config)
            r, h, c = _targets(backbone, big, small, config=config)
            t_rgb.append(np.asarray(r)[:real])
            t_heat.append(np.asarray(h)[:real])
            t_concept.append(np.asarray(c)[:real])
            bar.update(real)
        t_concept = np.concatenate(t_concept)
        keys = jax.random.split(jax.random.fold_in(key, 10_000 + index), len(s_idx))
        s_rgb, s_heat, rects = [], [], []
        for b, real in index_batches(len(s_idx), batch):
            wboxes, rect = _search_boxes(gt[s_idx[b]], keys[b], config.context)
            big, small = _crops(kept[s_idx[b]], wboxes, hw, config=config)
            r, h = _searches(backbone, big, small, t_concept[t_idx[b]])
            s_rgb.append(np.asarray(r)[:real])
            s_heat.append(np.asarray(h)[:real])
            rects.append(np.asarray(rect)[:real])
            bar.update(real)
        parts.append(Samples(np.concatenate(t_rgb), np.concatenate(t_heat),
                             np.concatenate(s_rgb), np.concatenate(s_heat),
                             np.concatenate(rects), (t_idx + offset).astype(np.int32)))
        offset += len(gt)
        del kept
    bar.close()
    return concatenated(parts, Samples)


def concatenated(parts, kind):
    """One ``kind`` (a NamedTuple of arrays) of the per-sequence ``parts``, field by field;
    ValueError when there are none."""
    if not parts:
        raise ValueError("training data: no sequences to sample")
    return kind(*(np.concatenate(field) for field in zip(*parts)))


def cached(path, settings: dict, make, *, kind=Samples):
    """``make()``'s samples (a NamedTuple ``kind`` of arrays), stored at ``path`` (.npz) with a
    digest of ``settings``; a stored file with the same digest is read instead of computed
    again."""
    path = Path(path)
    digest = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]
    if path.is_file():
        with np.load(path) as data:
            if str(data["digest"]) == digest:
                return kind(*(np.array(data[f]) for f in kind._fields))
    samples = make()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, digest=digest, **samples._asdict())
    tmp.replace(path)
    return samples
