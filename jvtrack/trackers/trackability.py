"""The track-ability check at initialization, shared by the trackers (eqs. 4.3, 4.4; 5.2.1).

A tracker marks the window pixels its first-frame model takes for the target (the color
tracker: colors with a positive vote, eq. 4.1; the vote tracker: unique cells, 5.2);
:func:`score` turns them into ``(S_t - S_b) / S_x`` (target pixels that vote for the target,
minus surround pixels that do, over the box area) and the verdict follows from the
dissertation's two thresholds. :func:`describe` reads a :class:`Trackability` back into Python
values (:class:`TrackabilityCheck`) once it is computed.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

THRESHOLDS = (0.5, 0.2)  # tracked above the first, may be tracked above the second (4.4)
CANNOT_BE_TRACKED, MAY_BE_TRACKED, TRACKABLE = 0, 1, 2  # Trackability.verdict codes
VERDICTS = ("cannot be tracked", "may be tracked", "tracked")  # indexed by the codes


class Trackability(NamedTuple):
    """Score and verdict of the track-ability check."""

    score: jax.Array    # () float32 (S_t - S_b) / S_x, at most 1
    verdict: jax.Array  # () int32 TRACKABLE / MAY_BE_TRACKED / CANNOT_BE_TRACKED


class TrackabilityCheck(NamedTuple):
    """The track-ability check as Python values (what :func:`jvtrack.api.trackability` returns);
    ``str()`` gives ``"0.532 (tracked)"``."""

    score: float  # (S_t - S_b) / S_x, at most 1
    verdict: str  # one of VERDICTS

    def __str__(self) -> str:
        return f"{self.score:.3f} ({self.verdict})"


def score(votes_target, in_box, inside):
    """The track-ability score ``(S_t - S_b) / S_x`` (eq. 4.3) of a first-frame window.

    Args:
      votes_target: (N, N) bool, window pixels whose descriptor the model takes for the target.
      in_box: (N, N) bool, pixels of the target box; inside: (N, N) bool, pixels in the image.
    Returns:
      () float32: ``S_t`` = box pixels voting target, ``S_b`` = other window pixels (the
      surround, inside the image) voting target, ``S_x`` = box pixels (at least 1).
    """
    target = in_box & inside
    s_x = jnp.maximum(jnp.sum(target), 1)
    s_t = jnp.sum(votes_target & target)
    s_b = jnp.sum(votes_target & ~in_box & inside)
    return ((s_t - s_b) / s_x).astype(jnp.float32)


def from_score(score) -> Trackability:
    """:class:`Trackability` of a () score under :data:`THRESHOLDS`."""
    score = jnp.asarray(score, jnp.float32)
    hi, lo = THRESHOLDS
    verdict = jnp.where(score > hi, TRACKABLE,
                        jnp.where(score > lo, MAY_BE_TRACKED, CANNOT_BE_TRACKED))
    return Trackability(score, verdict.astype(jnp.int32))


def prefers_gradients(color_score, gradient_score):
    """() bool: a tracker reads intensity and gradient descriptors
    (:mod:`jvtrack.kernels.intensity_gradient`) instead of colors.

    The reading of 5.3 (Table 5.1): "color is not a very good descriptor for many sequences
    [...] if the track-ability score is less than 0.2, the algorithm does not track the object.
    For such sequences, one needs to use more complicated descriptors". So: when the color
    descriptors' first-frame score says "cannot be tracked" (at most ``THRESHOLDS[1]``, eq. 4.4)
    and the intensity and gradient descriptors' score is higher. On gray footage (saturation 0,
    hue undefined) color is intensity alone and loses; where color separates the target, it is
    kept.

    Args:
      color_score, gradient_score: () float :func:`score` of the two descriptors on the same
        first-frame window.
    Returns:
      () bool.
    """
    color_score = jnp.asarray(color_score, jnp.float32)
    return (color_score <= THRESHOLDS[1]) & (jnp.asarray(gradient_score, jnp.float32)
                                              > color_score)


def describe(result: Trackability) -> TrackabilityCheck:
    """The score of a computed :class:`Trackability` as a float and its verdict in words
    (:data:`VERDICTS`)."""
    return TrackabilityCheck(float(result.score), VERDICTS[int(result.verdict)])
