"""The vote tracker's static configuration, numeric parameters and presets.

:class:`VoteConfig` holds what sets shapes and code paths (a static argument of the jitted
steps); :class:`VoteParams` the numbers one may sweep with ``vmap`` (each a () float32 array).
The dissertation's values are those of its experimental setup (section 5.3.1): a search window
2.8 times the box, a first grid of 16^3 cells, theta_u = 0.05, theta_v = 0.2, per-axis scales
0.9-1.1 and a motion model over the last 10 frames.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import numpy as np

from jvtrack.trackers.driver import params_from


@dataclasses.dataclass(frozen=True)
class VoteConfig:
    """Static configuration (shapes and code paths)."""

    window: int = 96  # side of the normalized search window, px
    window_ratio: float = 2.8  # window side / box side, per axis (5.3.1)
    # True: one resampling scale for both axes, the window square in image px, window_ratio x
    # the box's geometric-mean side, so the box keeps its aspect and spans box_px^2 window px
    # of area (DSST's and CSRT's canonical template area; decision record 37); False:
    # window_ratio x the box per axis, the box stretched to box_px x box_px (5.3.1 per axis)
    isotropic: bool = False
    base: int = 16  # first grid of the HSV space per axis (5.3.1)
    depth: int = 1  # maximum number of 2^3 splits of a cell
    codebook: int = 5  # R-table: codebook x codebook displacement entries per cell
    vote_radius: int = 5  # px, neighborhood of the Gaussian vote weighting (5.5)
    search_radius: int = 6  # px, candidate centers within +-radius of the voted center
    # per-axis scales of the state search (5.3.1)
    scales: tuple[float, ...] = (0.9, 0.925, 0.95, 0.975, 1.0, 1.025, 1.05, 1.075, 1.1)
    history: int = 10  # frames in the motion model (5.3.1)
    lambda_grid: int = 4  # Lambda compares target counts pooled on a lambda_grid^3 HSV grid
    # scale likelihood: the ring reaches surround x the box per axis (equal area)
    surround: float = 2.0**0.5
    # per-axis box scales tried on the first frame (search.core)
    core_scales: tuple[float, ...] = tuple(float(x) for x in np.geomspace(0.5, 1.5, 45))
    # a correlation filter on gradient orientations observes the center in 5.9, and candidate
    # centers are searched around its peak too (False: chapter 5's observations only)
    appearance: bool = True
    # isotropic window scales at which the filter's peak observes the scale (None: none; used
    # only with appearance)
    filter_scales: tuple[float, ...] | None = (0.95, 1.0, 1.05)
    filter_cell: int = 4  # the filter's feature cells, window px (HOG's and KCF's 4)
    # consecutive lost frames after which the first frame's model also searches a window
    # redetect_zoom times wider (redetect; None: never; the color tracker's 4.2.5 waits 5)
    redetect_after: int | None = None
    redetect_zoom: float = 3.0  # the re-detection window / the step's window, per axis
    # the votes' and the filter's center log-likelihoods weighed by their per-frame sharpness
    # (peak-to-sidelobe ratio / its running mean), equal sharpness giving vote_weight and
    # filter_weight (sharpness; used only with appearance; decision record 49)
    sharpness_weighting: bool = False

    def __post_init__(self):
        if (self.window < 16 or self.window_ratio <= 1 or self.codebook < 1 or self.history < 2
                or self.filter_cell < 1 or self.window % self.filter_cell):
            raise ValueError(f"VoteConfig: invalid {self}")
        if self.redetect_after is not None and (self.redetect_after < 1
                                                or self.redetect_zoom <= 1):
            raise ValueError(f"VoteConfig: redetect_after must be >= 1 and redetect_zoom > 1, "
                             f"got {self.redetect_after}, {self.redetect_zoom}")
        if self.sharpness_weighting and not self.appearance:
            raise ValueError("VoteConfig: sharpness_weighting weighs the votes against the "
                             "filter and needs appearance=True")
        if self.filter_scales is not None and (len(self.filter_scales) < 2
                                               or min(self.filter_scales) <= 0):
            raise ValueError(f"VoteConfig: filter_scales must be two or more positive scales, got "
                             f"{self.filter_scales}")

    @property
    def box_px(self) -> float:
        """Side of the target box in window px (its geometric-mean side when ``isotropic``)."""
        return self.window / self.window_ratio


class VoteParams(NamedTuple):
    """Numeric parameters (each a () float32 array; a leading axis sweeps them with vmap)."""

    theta_u: jax.Array  # uniqueness threshold of unique cells (5.2)
    theta_v: jax.Array  # center vote threshold, fraction of the reference peak
    theta_h: jax.Array  # cell trust: largest allowed old / new target count ratio (5.7)
    theta_l: jax.Array  # cell trust: smallest allowed ratio
    min_count: jax.Array  # N_t: a cell splits only with more descriptors than this
    vote_sigma: jax.Array  # Gaussian vote weighting sigma, fraction of the box side
    conf_sigma: jax.Array  # confidence map spatial sigma (5.8), fraction of the box side
    background_weight: jax.Array  # weight of the negative (non-unique) part of the confidence map
    # Gibbs likelihood exp(C / (temperature * C_1)) of the surround contrast (5.9)
    temperature: jax.Array
    # the votes' likelihood of a center in 5.9: (score / peak score) ** vote_weight
    vote_weight: jax.Array
    center_floor: jax.Array  # motion model: min center std per frame, fraction of the box side
    scale_floor: jax.Array  # motion model: min scale-change std per frame
    learn_power: jax.Array  # k: the learning factor is Lambda ** k (5.11)
    occlusion: jax.Array  # Lambda below this: occluded, lost, no update
    # the filter's likelihood of a center in 5.9: (response / peak) ** filter_weight
    filter_weight: jax.Array
    filter_rate: jax.Array  # the filter's learning rate per frame (not lost)
    filter_sigma: jax.Array  # the filter's Gaussian label sigma, fraction of the box side
    filter_lambda: jax.Array  # the filter's regularization, fraction of its mean energy
    # the filter learns from the features inside this multiple of the box (0: the whole window)
    filter_support: jax.Array
    # the filter's likelihood of a scale pair: (peak at sqrt(s_x s_y) / best) ** filter_scale_weight
    filter_scale_weight: jax.Array


def default_params(**overrides) -> VoteParams:
    """The default :class:`VoteParams`, with keyword overrides (floats).

    theta_u = 0.05 and theta_v = 0.2 are the dissertation's (5.3.1); the text gives no values
    for the others (decision records: "Vote tracker: the scale likelihood's temperature and the
    motion-model floors", "Vote tracker: the center votes as a second observation in 5.9",
    "Vote tracker: the other defaults are round values", "Vote tracker: a correlation filter").
    """
    values = dict(
        theta_u=0.05, theta_v=0.2, theta_h=3.0, theta_l=1 / 3, min_count=8.0, vote_sigma=0.08,
        conf_sigma=0.1, background_weight=0.5, temperature=0.1, vote_weight=0.7,
        center_floor=0.5, scale_floor=0.04, learn_power=2.0, occlusion=0.3,
        filter_weight=4.0, filter_rate=0.025, filter_sigma=0.1, filter_lambda=0.01,
        filter_scale_weight=20.0, filter_support=2.0,
    )
    return params_from(VoteParams, values, overrides)


# 5.3.1: window 2.8 x the box per axis, 16^3 cells, scales 0.9..1.1, 10 frames of motion
PAPER = VoteConfig(appearance=False)  # chapter 5's observations only (5.3.1's setup)
DEFAULT = VoteConfig()  # with the correlation filter (decision record 17)

__all__ = ["DEFAULT", "PAPER", "VoteConfig", "VoteParams", "default_params"]
