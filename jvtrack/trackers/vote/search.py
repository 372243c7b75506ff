"""Target tracking (section 5.2.3): the confidence map (5.8) and the MAP state (5.9).

The readings chosen where the text is open:

- Confidence map (5.8): ``d(C) * exp(-dist^2 / (2 sigma^2))`` for pixels of unique cells, with
  ``dist`` the distance of the pixel's displacement from the voted center to the nearest
  R-table entry of its cell (to the entry's rectangle, so 0 inside it); pixels of other cells
  get ``-background_weight * max(-d, 0)``, so background colors count against a box.
- Observation model of 5.9: ``p(Y | X) ~ C(X)`` read as a Gibbs likelihood
  ``exp(C(X) / (temperature * C_1))`` of the surround contrast ``C(X)``
  (:func:`jvtrack.kernels.scale_search.surround_contrast`: mean confidence in the box less the
  mean in the equal-area ring around it): a box sum grows with the box wherever the map is
  positive, so it cannot tell the target's size, while the contrast has its maximum where the
  box fits the region of high confidence. That region may be only part of the target (a shirt,
  not the legs), so the contrast is taken of the box ``core`` times the candidate, ``core`` (per
  axis) the best-contrast size / the box on the first frame (:func:`core`), and ``C_1`` its
  first-frame contrast (the temperature is relative to how well the map separates this
  target).
- Motion model of 5.9: a zero-mean Gaussian on the per-frame change of center and scale whose
  spread is the RMS change over the last ``history`` boxes, with a floor; a zero mean rather
  than a fitted one keeps a lost track from running away on its last velocity.
- Further observations (not in the text): the center votes (trusted ones only,
  :func:`jvtrack.trackers.vote.voting.log_likelihood`), as the text's remark that the result
  "is not solely depending on the voting center but also the confidence map" (5.3, Figure 5.10)
  asks for both, and the correlation filter's response on center and scale
  (:mod:`jvtrack.trackers.vote.appearance`). Each is a log-likelihood ratio to its best value,
  floored (:func:`log_ratio`), added to the log posterior.
- Candidates: every center within ``search_radius`` px of the voted (or predicted) center, with
  every per-axis scale pair of ``config.scales`` (5.3.1: 0.9-1.1) of the previous size.
"""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jvtrack.kernels import scale_search
from jvtrack.trackers.vote import model, window
from jvtrack.trackers.vote.config import VoteConfig, VoteParams

# an observation's likelihood ratio floor: a candidate it rules out costs log(1e-3) ~ -7, not -inf
LIKELIHOOD_FLOOR = 1e-3


def log_ratio(values, best):
    """``log(max(values / best, LIKELIHOOD_FLOOR))`` (float32, ``best`` floored at 1e-9): an
    observation's log-likelihood of candidates relative to its best one."""
    return jnp.log(jnp.maximum(values / jnp.maximum(best, 1e-9), LIKELIHOOD_FLOOR))


def shifts(config: VoteConfig, *, step: int = 1) -> np.ndarray:
    """(M, 2) float32 (dx, dy) candidate offsets, every ``step`` px within +-``search_radius``."""
    r = np.arange(-config.search_radius, config.search_radius + 1, step, dtype=np.float32)
    gx, gy = np.meshgrid(r, r, indexing="xy")
    return np.stack([gx.reshape(-1), gy.reshape(-1)], axis=1)


def confidence(maps: model.PixelMaps, inside, center, size, config: VoteConfig,
               params: VoteParams):
    """(N, N) float32 confidence map (5.8) of a window around the window-px (2,) ``center`` for
    a box of (2,) window-px ``size`` (see the module docstring; ``inside``: (N, N) bool
    in-image mask, outside it 0)."""
    p = jnp.arange(config.window, dtype=jnp.float32)
    if config.isotropic:  # the entries follow the box's aspect
        entry = jnp.asarray(model.entry_fractions(config), jnp.float32) * size  # (K, 2)
        half = size / (2 * config.codebook)  # (2,) half an entry's rectangle
    else:  # B x B: static
        entry = jnp.asarray(model.entry_fractions(config) * config.box_px, jnp.float32)
        half = jnp.full((2,), config.box_px / (2 * config.codebook))
    dx = jnp.maximum(jnp.abs((p - center[0])[:, None] - entry[None, :, 0]) - half[0], 0.0)
    dy = jnp.maximum(jnp.abs((p - center[1])[:, None] - entry[None, :, 1]) - half[1], 0.0)
    dist2 = dy[:, None, :] ** 2 + dx[None, :, :] ** 2  # (N, N, K)
    present = maps.entries >= 0.5
    nearest = jnp.min(jnp.where(present, dist2, jnp.inf), axis=-1)
    sigma = params.conf_sigma * config.box_px
    positive = jnp.where(maps.unique, maps.uniqueness * jnp.exp(-nearest / (2.0 * sigma**2)), 0.0)
    negative = jnp.where(maps.unique | ~inside, 0.0, jnp.maximum(-maps.uniqueness, 0.0))
    return positive - params.background_weight * negative


def core(confidence_map, inside, size, config: VoteConfig):
    """(2,) float32 per-axis size of the best-contrast box / the first box, and its () contrast.

    The surround contrast of boxes ``config.core_scales`` x the first box (of (2,) window-px
    ``size``) per axis around its center, on the first frame's (N, N) map: the unique colors
    may cover only part of the target, and the scored box keeps this ratio to the candidate box.
    """
    f = np.asarray(config.core_scales, np.float32)
    fx, fy = np.meshgrid(f, f, indexing="ij")
    pairs = jnp.asarray(np.stack([fx.reshape(-1), fy.reshape(-1)], axis=1))
    scores = scale_search.surround_contrast(
        confidence_map, scale_search.valid_rectangle(inside), window.center(config)[None],
        pairs * size, surround=config.surround)[0]
    best = jnp.argmax(scores)
    return pairs[best], scores[best]


def motion(history, count, box, config: VoteConfig, params: VoteParams) -> scale_search.Motion:
    """The motion model of 5.9 in window px: :func:`jvtrack.kernels.scale_search.motion_model`
    of the (L, 4) ``[cx, cy, w, h]`` image-px ``history`` (``count`` valid rows) with zero mean
    and floors ``center_floor`` box sides and ``scale_floor``, the center part converted to
    window px of the window around the previous (4,) ``box`` (x and y scale differently when
    the window is resampled per axis)."""
    floor = jnp.concatenate([params.center_floor * box[2:], jnp.full((2,), params.scale_floor)])
    fitted = scale_search.motion_model(history, count, floor=floor, zero_mean=True)
    px = config.window / window.image_box(box, config)[2:]  # window px per image px, (x, y)
    unit = jnp.concatenate([px, jnp.ones((2,), jnp.float32)])
    return scale_search.Motion(mean=fitted.mean * unit, std=fitted.std * unit)


def map_state(confidence_map, inside, centers, size, motion_model: scale_search.Motion,
              core_size, contrast, center_log_likelihood, scale_log_likelihood,
              config: VoteConfig, params: VoteParams) -> scale_search.SearchResult:
    """The MAP state (5.9) among (M, 2) window-px ``centers`` and the scale pairs of
    ``config.scales`` of the previous box (at the window's center, (2,) window-px ``size``).

    Args:
      confidence_map: (N, N) float32 (:func:`confidence`); inside: (N, N) bool in-image mask.
      centers: (M, 2) float32 candidate centers; motion_model: :func:`motion`.
      core_size: (2,) float32 and contrast: () float32, from :func:`core` on the first frame.
      center_log_likelihood: (M,) float32 further observations of the center.
      scale_log_likelihood: (S, S) float32 further observation of the scale pair, or None.
    Returns:
      :class:`jvtrack.kernels.scale_search.SearchResult` in window px.
    """
    return scale_search.map_search(
        confidence_map, valid=scale_search.valid_rectangle(inside),
        prev_center=window.center(config),
        prev_size=size, centers=centers,
        scales=config.scales, motion=motion_model, temperature=params.temperature * contrast,
        core=core_size, surround=config.surround, center_log_likelihood=center_log_likelihood,
        scale_log_likelihood=scale_log_likelihood)


__all__ = ["LIKELIHOOD_FLOOR", "confidence", "core", "log_ratio", "map_state", "motion", "shifts"]
