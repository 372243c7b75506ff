"""The unique feature vote tracker (dissertation chapter 5), as a pure init/step pair.

Each frame is read on a search window 2.8 times the previous box (5.3.1), resampled to a fixed
size (:mod:`~jvtrack.trackers.vote.window`). The step follows chapter 5's sections; numbers in
parentheses are its equations:

- :mod:`~jvtrack.trackers.vote.model`, with :mod:`~jvtrack.trackers.vote.cells`: the unique
  target representation of 5.2.1 and its update of 5.2.4: HSV descriptor counts, the
  non-uniform cells and their uniqueness (5.1, 5.2), an R-table per cell, the cell trust check
  (5.7), the performance measure Lambda (5.10) and the Lambda-weighted update (5.11), and the
  track-ability check of 5.2.1.
- :mod:`~jvtrack.trackers.vote.voting`: target center voting of 5.2.2 (5.3-5.6) and the vote
  threshold theta_v.
- :mod:`~jvtrack.trackers.vote.search`: target tracking of 5.2.3: the confidence map (5.8) and
  the MAP state over per-axis scales and centers under a Gaussian motion model (5.9).
- :mod:`~jvtrack.trackers.vote.appearance`: a correlation filter, a further observation of
  center and scale in 5.9 (not in the dissertation; ``VoteConfig.appearance``, on by default;
  ``appearance=False`` is chapter 5's tracker alone).
- :mod:`~jvtrack.trackers.vote.redetect`: after ``redetect_after`` lost frames, the first
  frame's model searches a wider window and the target is found again where it passes the
  step's gates (not in chapter 5; ``VoteConfig.redetect_after``, off by default).
- :mod:`~jvtrack.trackers.vote.sharpness`: the votes' and the filter's center terms weighed by
  their per-frame peak-to-sidelobe ratios (not in chapter 5; ``VoteConfig.sharpness_weighting``,
  off by default).
- :mod:`~jvtrack.trackers.vote.config`: :class:`VoteConfig`, :class:`VoteParams` and the presets.

The readings chosen where the text is open, each stated in full in its module: the
descriptors are HSV on a fine grid and the R-table is kept per first-level cell (model); the
delta of 5.10 is a histogram intersection of the old and new target counts on the unique cells
(model); ``p(Y | X) ~ C(X)`` of 5.9 is a Gibbs likelihood of the box's surround contrast on the
confidence map, under a zero-mean motion prior (search). Not in the text: the trusted votes and
the filter are observations of the center (and the filter of the scale) in 5.9 beside the
confidence map; while lost (Lambda < ``occlusion``) the box keeps its size. The measurements
behind the defaults are decision records ("Vote tracker: ...").
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jvtrack.kernels import boxes, correlation_filter, hough
from jvtrack.trackers.driver import LOST, TRACKED, Tracker
from jvtrack.trackers.trackability import Trackability, from_score, prefers_gradients
from jvtrack.trackers.vote import (
    appearance,
    model,
    redetect,
    search,
    sharpness,
    voting,
    window,
)
from jvtrack.trackers.vote.config import DEFAULT, PAPER, VoteConfig, VoteParams, default_params


class VoteState(NamedTuple):
    """Tracker state (fixed shapes; F fine bins, C0 level-0 cells, K codebook entries)."""

    box: jax.Array  # (4,) float32 [x, y, w, h] image px
    target: jax.Array  # (F,) float32 target descriptor counts per fine bin
    background: jax.Array  # (F,) float32 background descriptor counts per fine bin
    codebook: jax.Array  # (C0, K) float32 R-table counts per level-0 cell and displacement entry
    vote_ref: jax.Array  # () float32 reference center vote peak
    core: jax.Array  # (2,) float32 size of the best-contrast box / the box, per axis (1st frame)
    contrast: jax.Array  # () float32 its surround contrast on the first frame
    history: jax.Array  # (L, 4) float32 [cx, cy, w, h] of the last L boxes, oldest first
    count: jax.Array  # () int32 valid rows of ``history``
    trackability: jax.Array  # () float32 track-ability score at initialization
    lost: jax.Array  # () bool the target was occluded / lost in the last frame
    lost_count: jax.Array  # () int32 consecutive lost frames up to the last
    # the first frame's counts (re-detection's model; zero-length without redetect_after)
    first: model.Counts
    redetect_ref: jax.Array  # () float32 the first model's peak on its first wide window
    # () bool the descriptors are intensity and gradients, not HSV (chosen on the first frame)
    gray: jax.Array
    # (C, n, n // 2 + 1) filter on n = N / filter_cell cells (C = 0 without it)
    appearance: correlation_filter.Filter
    # (2,) float32 running mean PSR of the votes and the filter (0 before the first step;
    # zero-length without sharpness_weighting)
    sharpness_ref: jax.Array


class VoteOutput(NamedTuple):
    """Per-frame output."""

    box: jax.Array  # (4,) float32 [x, y, w, h] image px
    score: jax.Array  # () float32 performance measure Lambda in [0, 1]
    lost: jax.Array  # () bool occluded / lost: no model update
    status: jax.Array  # () int32 driver.TRACKED, or driver.LOST when ``lost``
    vote: jax.Array  # () float32 center vote peak / reference peak
    trackability: jax.Array  # () float32 track-ability score of the first frame


def init(frame, box, image_hw, *, config: VoteConfig, params: VoteParams,
         weights=None) -> VoteState:
    """Learn the representation from the first frame.

    Args:
      frame: (H, W, 3) uint8 RGB (may be zero-padded beyond ``image_hw``).
      box: (4,) float32 ``[x, y, w, h]`` 0-based image px.
      image_hw: (2,) int32 real ``[height, width]``.
      config: :class:`VoteConfig` (static).
      params: :class:`VoteParams` (:func:`default_params`).
      weights: ignored (the vote tracker has no weights; the protocol's argument).
    Returns:
      :class:`VoteState`.
    """
    del weights
    box = jnp.asarray(box, jnp.float32)
    rgb, inside = window.crop(frame, box, image_hw, config)
    feats = appearance.features(rgb, config)
    center, size = window.center(config), window.box_size(box, config)

    def first_model(gray):
        bins = model.descriptors(rgb, gray, config)
        counts = model.learn(bins, inside, center, size, config)
        table = model.partition(counts.target, counts.background, config, params)
        return bins, counts, table, model.trackability_score(table, bins, inside, size, config,
                                                             params)

    # HSV, or intensity and gradients where colors cannot be tracked and these do better:
    # both first models are built once, and the chosen one is selected
    colored, gradients = first_model(False), first_model(True)
    gray = prefers_gradients(colored[3], gradients[3])
    bins, counts, table, score = jax.tree.map(lambda g, c: jnp.where(gray, g, c), gradients,
                                              colored)
    history = jnp.tile(jnp.concatenate([boxes.center(box), box[2:]])[None], (config.history, 1))
    filt = appearance.train(feats, inside, center, size, config, params)
    maps = model.pixel_maps(table, counts.codebook, bins, inside, config, params)
    ref = hough.peak(voting.scores(maps, size, config, params)).score
    core, contrast = search.core(search.confidence(maps, inside, center, size, config, params),
                                 inside, size, config)
    if config.redetect_after is None:
        first = jax.tree.map(lambda x: x[:0], counts)
        redetect_ref = jnp.float32(1.0)
    else:
        first = counts
        redetect_ref = redetect.reference(frame, box, image_hw, counts, gray, config, params)
    return VoteState(
        box=box,
        target=counts.target,
        background=counts.background,
        codebook=counts.codebook,
        vote_ref=jnp.maximum(ref, 1e-6),
        core=core,
        contrast=jnp.maximum(contrast, 1e-3),
        history=history,
        count=jnp.int32(1),
        trackability=score,
        lost=jnp.bool_(False),
        lost_count=jnp.int32(0),
        first=first,
        redetect_ref=redetect_ref,
        gray=gray,
        appearance=filt,
        sharpness_ref=jnp.zeros((2 if config.sharpness_weighting else 0,), jnp.float32),
    )


@functools.partial(jax.jit, static_argnames="config")
def trackability(frame, box, image_hw, *, config: VoteConfig, params: VoteParams,
                 weights=None) -> Trackability:
    """Track-ability check of a first frame (5.2.1, 4.3, 4.4).

    Args: as :func:`init`.
    Returns:
      :class:`Trackability`: score ``(S_t - S_b) / S_x`` and verdict (``VERDICTS[verdict]``:
      > 0.5 trackable, > 0.2 may be tracked, otherwise cannot be tracked).
    """
    score = init(frame, box, image_hw, config=config, params=params, weights=weights).trackability
    return from_score(score)


def step(state: VoteState, frame, image_hw, *, config: VoteConfig, params: VoteParams,
         weights=None) -> tuple[VoteState, VoteOutput]:
    """Track one frame.

    Args:
      state: :class:`VoteState` from :func:`init` or the previous step.
      frame: (H, W, 3) uint8 RGB (may be zero-padded beyond ``image_hw``).
      image_hw: (2,) int32 real ``[height, width]``.
      config, params, weights: as :func:`init`.
    Returns:
      ``(state, VoteOutput)``.
    """
    del weights
    table = model.partition(state.target, state.background, config, params)
    rgb, inside = window.crop(frame, state.box, image_hw, config)
    feats = appearance.features(rgb, config)
    bins = model.descriptors(rgb, state.gray, config)
    size = window.box_size(state.box, config)  # the previous box, window px
    maps = model.pixel_maps(table, state.codebook, bins, inside, config, params)
    motion = search.motion(state.history, state.count, state.box, config, params)
    predicted = window.center(config) + motion.mean[:2]
    # center voting (5.3-5.6) with the vote threshold theta_v
    scores = voting.scores(maps, size, config, params)
    peak = hough.peak(scores)
    vote = peak.score / state.vote_ref
    trusted = vote >= params.theta_v
    voted = jnp.where(trusted, peak.center, predicted)
    centers = voted + jnp.asarray(search.shifts(config))
    if config.appearance:  # the filter's response, and candidates around its peak too
        response = appearance.locate(state.appearance, feats, config, params)
        centers = jnp.concatenate([centers, appearance.candidates(response, config)])
    # the votes as a second observation of the center in 5.9 (none when they are not trusted)
    vote_ll = voting.log_likelihood(scores, peak, centers, params)
    sharp_ref = state.sharpness_ref
    if config.sharpness_weighting:  # each term weighed by its map's sharpness on this frame
        sharp = sharpness.of_maps(scores, peak, response, config)
        sharp_ref = sharpness.reference(state.sharpness_ref, sharp)
        w_votes, w_filter = sharpness.weights(sharp, sharp_ref, trusted)
        vote_ll = w_votes * vote_ll
    center_ll = jnp.where(trusted, vote_ll, 0.0)
    scale_ll = None
    if config.appearance:
        filter_ll = appearance.center_log_likelihood(response, centers, config, params)
        if config.sharpness_weighting:
            filter_ll = w_filter * filter_ll
        center_ll = center_ll + filter_ll
        if config.filter_scales:
            scale_ll = appearance.scale_log_likelihood(state.appearance, state.box, frame,
                                                       image_hw, response.peak.score, config,
                                                       params)
    # confidence map (5.8) and MAP state (5.9)
    found = search.map_state(search.confidence(maps, inside, voted, size, config, params),
                             inside, centers, size, motion, state.core, state.contrast,
                             center_ll, scale_ll, config, params)
    # performance measure (5.10) and update (5.11) with cell trust (5.7)
    old = model.Counts(target=state.target, background=state.background, codebook=state.codebook)
    updated = model.update(old, model.learn(bins, inside, found.center, found.size, config),
                           table, config, params)
    filt = state.appearance
    if config.appearance:
        filt = appearance.update(filt, feats, inside, found.center, found.size, updated.lost,
                                 config, params)
    # image box: the scale is kept while lost (an occluder says nothing about the target size)
    scale = jnp.where(updated.lost, 1.0, found.scale)
    center_img = boxes.points_to_image(found.center[None], window.image_box(state.box, config),
                                       out_hw=(config.window, config.window))[0]
    size_img = state.box[2:] * scale
    box = boxes.from_center(center_img, size_img)
    history = jnp.concatenate([state.history[1:], jnp.concatenate([center_img, size_img])[None]])
    count = jnp.minimum(state.count + 1, config.history)
    lost = updated.lost
    if config.redetect_after is not None:  # the first model searches a wider window
        found = jax.lax.cond(
            state.lost_count >= config.redetect_after,
            lambda: redetect.detect(frame, state.box, image_hw, state.first, state.redetect_ref,
                                    state.gray, config, params),
            redetect.nothing)
        again = lost & found.found  # found again: the last size, a new motion history
        box = jnp.where(again, boxes.from_center(found.center, state.box[2:]), box)
        row = jnp.concatenate([found.center, state.box[2:]])
        history = jnp.where(again, jnp.tile(row[None], (config.history, 1)), history)
        count = jnp.where(again, 1, count)
        lost = lost & ~again
    new_state = VoteState(
        box=box,
        target=updated.counts.target,
        background=updated.counts.background,
        codebook=updated.counts.codebook,
        vote_ref=model.blend(state.vote_ref, jnp.maximum(peak.score, 1e-6), updated.rate),
        core=state.core,
        contrast=state.contrast,
        history=history,
        count=count,
        trackability=state.trackability,
        lost=lost,
        lost_count=jnp.where(lost, state.lost_count + 1, 0).astype(jnp.int32),
        first=state.first,
        redetect_ref=state.redetect_ref,
        gray=state.gray,
        appearance=filt,
        sharpness_ref=(sharpness.next_reference(sharp_ref, sharp, lost, params)
                       if config.sharpness_weighting else sharp_ref),
    )
    status = jnp.where(lost, LOST, TRACKED).astype(jnp.int32)
    return new_state, VoteOutput(box=box, score=updated.performance, lost=lost, status=status,
                                 vote=vote, trackability=state.trackability)


TRACKER = Tracker(name="vote", init=init, step=step, default_config=DEFAULT,
                  default_params=default_params, trackability=trackability, load_weights=None)

__all__ = [
    "DEFAULT",
    "LOST",
    "PAPER",
    "TRACKED",
    "TRACKER",
    "VoteConfig",
    "VoteOutput",
    "VoteParams",
    "VoteState",
    "default_params",
    "init",
    "step",
    "trackability",
]
