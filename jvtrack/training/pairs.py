"""Exemplar / search pairs for the Siamese head: frozen stride-16 maps computed once, cached.

A pair is what :func:`jvtrack.trackers.concept.step` correlates with ``localizer="siamese"``:
the *exemplar* window (twice the true box of the target frame) and a *search* window (twice a
box moved about the true box of a frame of the same sequence, up to ``max_gap`` frames away),
each resampled to ``config.backbone_size`` pixels and taken through the frozen backbone to its
stride-16 map (:func:`jvtrack.networks.efficientnet.features_and_mid`, the tracker's own pass);
the truth is the search frame's box center in search-window fractions.

Augmentation, drawn once per window when the cache is built (the backbone is frozen, so the
training steps see the cached maps): the search box's shift and scale (the truncated Laplace
distributions of :mod:`~jvtrack.training.sampler`, with wider ``b``, so that the motion prior
sees the displacements the tracker meets, up to 0.6 box sides); every search window is gray
(its luminance in the three channels) with probability ``gray_fraction``, otherwise its
channels are scaled by ``exp(N(0, COLOR_SIGMA))`` each (a color cast).
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from jvtrack.kernels import boxes as boxes_lib
from jvtrack.networks import efficientnet
from jvtrack.trackers import concept
from jvtrack.training import dataset, sampler

COLOR_SIGMA = 0.1  # std of the log gain of each channel (color augmentation)
LUMA = (0.299, 0.587, 0.114)  # ITU-R BT.601 weights of the gray augmentation (as cv2's)


class Pairs(NamedTuple):
    """Cached pairs (numpy, host memory); maps (h, w) = backbone_size / 16."""

    exemplar: np.ndarray  # (F, h, w, 112) float16 stride-16 maps of the exemplar windows
    search: np.ndarray  # (N, h, w, 112) float16 stride-16 maps of the search windows
    center: np.ndarray  # (N, 2) float32 true center [u, v] in search-window fractions
    target: np.ndarray  # (N,) int32 index into exemplar


def color_jitter(key, rgb, *, gray_fraction):
    """One window (S, S, 3) float32 [0, 255] made gray with probability ``gray_fraction``, else
    each channel scaled by ``exp(N(0, COLOR_SIGMA))``; clipped to [0, 255]."""
    k_gray, k_gain = jax.random.split(key)
    gray = jnp.broadcast_to((rgb @ jnp.asarray(LUMA, jnp.float32))[..., None], rgb.shape)
    cast = rgb * jnp.exp(COLOR_SIGMA * jax.random.normal(k_gain, (3,)))
    return jnp.clip(jnp.where(jax.random.bernoulli(k_gray, gray_fraction), gray, cast), 0, 255)


@functools.partial(jax.jit, static_argnames="config")
def _crops(frames, wboxes, image_hw, *, config):
    """Backbone crops (B, S, S, 3) float32 of windows (B, 4) of frames (B, H, W, 3)."""
    return jax.vmap(lambda f, w: concept.window_crops(f, w, image_hw, config)[0])(frames, wboxes)


@jax.jit
def _maps(backbone, big):
    """Stride-16 maps (B, h, w, 112) float16 of crops (B, S, S, 3)."""
    return efficientnet.features_and_mid(backbone, big)[1].astype(jnp.float16)


@functools.partial(jax.jit, static_argnames=("b_shift", "b_scale"))
def _search_boxes(boxes, keys, context, *, b_shift, b_scale):
    """Search windows (B, 4) about true boxes (B, 4) moved by sampled motions, and the true
    centers (B, 2) in their fractions."""
    def one(box, key):
        motion = sampler.sample_motion(key, b_shift=b_shift, b_scale=b_scale)
        wbox = boxes_lib.scale(sampler.moved_box(box, motion), context)
        rect = concept.to_fractions(box, wbox)
        return wbox, (rect[:2] + rect[2:]) / 2.0

    return jax.vmap(one)(boxes, keys)


@functools.partial(jax.jit, static_argnames="gray_fraction")
def _jittered(keys, big, *, gray_fraction):
    return jax.vmap(lambda k, x: color_jitter(k, x, gray_fraction=gray_fraction))(keys, big)


def build(seqs, key, backbone, *, config=concept.DEFAULT, per_frame: int = 2,
          max_gap: int = 100, static_fraction: float = 0.0, b_shift: float = 0.2,
          b_scale: float = 0.1, gray_fraction: float = 0.25, batch: int = 8,
          desc: str = "pairs") -> Pairs:
    """Pairs of the sequences (see the module docstring), sequence by sequence (only one
    sequence's frames are held in memory).

    Args:
      seqs: :class:`jvtrack.sequences.Sequence` list; frames without a valid box are skipped.
      key: PRNG key of the motions and colors; the frame pairs use a numpy generator seeded
        from it.
      backbone: EfficientNet-Lite0 params.
      per_frame, max_gap, static_fraction: see :func:`~jvtrack.training.sampler.frame_pairs`.
      b_shift, b_scale: the Laplace scales of the search box's shift (box sides) and size
        change (:func:`~jvtrack.training.sampler.sample_motion`).
      gray_fraction: share of gray search windows.
    """
    parts, offset = [], 0
    total = sum(int(dataset.valid_boxes(s.boxes).sum()) * (per_frame + 1) for s in seqs)
    bar = tqdm(total=total, desc=desc, unit="window", leave=False)
    for index, (kept, gt, hw, t_idx, s_idx) in enumerate(dataset.sequence_pairs(
            seqs, key, per_frame=per_frame, max_gap=max_gap, static_fraction=static_fraction)):
        exemplar = []
        for b, real in dataset.index_batches(len(gt), batch):
            wboxes = jax.vmap(lambda x: concept.window_box(x, config))(gt[b])
            exemplar.append(np.asarray(_maps(backbone, _crops(kept[b], wboxes, hw,
                                                              config=config)))[:real])
            bar.update(real)
        motion_keys = jax.random.split(jax.random.fold_in(key, 10_000 + index), len(s_idx))
        color_keys = jax.random.split(jax.random.fold_in(key, 20_000 + index), len(s_idx))
        search, centers = [], []
        for b, real in dataset.index_batches(len(s_idx), batch):
            wboxes, center = _search_boxes(gt[s_idx[b]], motion_keys[b], config.context,
                                           b_shift=b_shift, b_scale=b_scale)
            big = _jittered(color_keys[b], _crops(kept[s_idx[b]], wboxes, hw, config=config),
                            gray_fraction=gray_fraction)
            search.append(np.asarray(_maps(backbone, big))[:real])
            centers.append(np.asarray(center)[:real])
            bar.update(real)
        parts.append(Pairs(np.concatenate(exemplar), np.concatenate(search),
                           np.concatenate(centers), (t_idx + offset).astype(np.int32)))
        offset += len(gt)
        del kept
    bar.close()
    return dataset.concatenated(parts, Pairs)
