"""The track-ability check at initialization, shared by the trackers (eqs. 4.3, 4.4; 5.2.1).

A tracker computes a score ``(S_t - S_b) / S_x`` from its own target model (target pixels that
vote for the target, minus surround pixels that do, over the box area); the verdict follows
from the dissertation's two thresholds.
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


def from_score(score) -> Trackability:
    """:class:`Trackability` of a () score under :data:`THRESHOLDS`."""
    score = jnp.asarray(score, jnp.float32)
    hi, lo = THRESHOLDS
    verdict = jnp.where(score > hi, TRACKABLE, jnp.where(score > lo, MAY_BE_TRACKED, CANNOT_BE_TRACKED))
    return Trackability(score, verdict.astype(jnp.int32))


def describe(result: Trackability) -> str:
    """``"0.53 (tracked)"``: the score and its verdict in words."""
    return f"{float(result.score):.3f} ({VERDICTS[int(result.verdict)]})"
