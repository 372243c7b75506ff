"""Pivot calibration: the tip in the holder frame, and D of (7.7), from a recording in which the
tip rests on one point while the holder is turned about it.

Every tracked pair i gives the holder frame (``tip.holder_frame``: R_i, center c_i); the tip
p (holder frame) and the pivot point q (world frame) satisfy ``R_i p + c_i = q``. Stacked,
``[R_i, -I] [p; q] = -c_i`` is a linear least-squares problem in 6 unknowns (needs rotations
about at least two axes). D = p_z (the text's distance along T / |T|); p_x, p_y is how far
the tip sits off the normal through the LED center.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.stereo import tip


class PivotCalibration(NamedTuple):
    tip_holder: jax.Array  # (3,) tip in the holder frame, length unit
    pivot: jax.Array  # (3,) pivot point in the frame of the LEDs
    rms: jax.Array  # () RMS distance of R_i p + c_i from the pivot
    used: jax.Array  # () int32 pairs used


@jax.jit
def calibrate(leds, ok):
    """Pivot calibration from LEDs (T, 3, 3) [red, green, blue] with ok (T,) bool.

    Give it the LEDs as triangulated (``pipeline.PipelineConfig(rigid_fit=False)``): the rigid
    fit's triangle is learned along the recording from its first pairs, and the lever arm
    fitted to those LEDs comes out shorter (docs/decisions/55-rigid-led-triangle.md).
    """
    rot, c = tip.holder_frame(jnp.where(ok[:, None, None], leds, 0.0))
    w = ok.astype(leds.dtype)[:, None, None]
    a = jnp.concatenate([rot, -jnp.broadcast_to(jnp.eye(3, dtype=leds.dtype), rot.shape)], -1)
    a = jnp.where(w > 0, a, 0.0).reshape(-1, 6)
    b = jnp.where(ok[:, None], -c, 0.0).reshape(-1)
    x = jnp.linalg.lstsq(a, b)[0]
    p, q = x[:3], x[3:]
    resid = jnp.einsum("tij,j->ti", rot, p) + c - q
    n = jnp.maximum(jnp.sum(ok), 1)
    rms = jnp.sqrt(jnp.sum(jnp.where(ok, jnp.sum(resid**2, -1), 0.0)) / n)
    return PivotCalibration(p, q, rms, jnp.sum(ok).astype(jnp.int32))


def save(path, cal: PivotCalibration) -> None:
    """pivot.json: {"tip_holder", "tip_offset" (= D = tip_holder z), "pivot", "rms", "pairs"}."""
    p = np.asarray(cal.tip_holder, float)
    Path(path).write_text(json.dumps({
        "tip_holder": p.tolist(), "tip_offset": float(p[2]),
        "pivot": np.asarray(cal.pivot, float).tolist(), "rms": float(cal.rms),
        "pairs": int(cal.used),
    }, indent=2) + "\n")


def load(path) -> np.ndarray:
    """The tip in the holder frame (3,) from a pivot.json (FileNotFoundError / ValueError)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"pivot calibration not found: {path}")
    try:
        p = np.asarray(json.loads(path.read_text())["tip_holder"], np.float64)
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError):
        raise ValueError(
            f"{path}: not a pivot calibration (expected a 'tip_holder' list)"
        ) from None
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{path}: tip_holder must be 3 finite numbers")
    return p
