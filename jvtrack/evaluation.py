"""OTB one-pass evaluation (OPE) of tracked boxes against ground truth.

The protocol (the OTB benchmark's, as the dissertation's evaluations use it):

- Frame 1's result is the ground truth. A later result that is NaN or has ``w <= 0`` or
  ``h <= 0`` is replaced by the previous result.
- Overlap: continuous IoU with ``x2 = x + w`` (the same number as the toolkit's "+1 pixel"
  formula). Center location error (CLE): distance of the box centers ``(x + w / 2, y + h / 2)``.
- Success curve: fraction of frames with ``IoU > t`` (strict) for the 21 thresholds
  ``t = k / 20``, ``k = 0..20``; its "AUC" is the mean of the 21 values (not a trapezoid).
- Precision curve: fraction of frames with ``CLE <= t`` for ``t = 0..50`` px; the precision score
  is the value at 20 px.
- Mean CLE, and the VOC success ratio (fraction of frames with ``IoU > 0.5``).
- Frames whose ground truth is invalid (any NaN, ``w <= 0`` or ``h <= 0``) are left out.
- Over several sequences: the curves are averaged per sequence (each sequence weighs the same),
  and every score is the mean of the per-sequence scores.

The core is written in ``jax.numpy`` with masks (no boolean indexing, no Python control flow on
values), so :func:`sequence_metrics` runs inside ``jit``/``vmap`` on device arrays; padding a
sequence with NaN ground-truth rows leaves its metrics unchanged (padding frames are left out),
which is how :func:`batch_metrics` evaluates sequences of different lengths together.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

# Thresholds as exact ratios k / 20 (correctly rounded), so an IoU of exactly 7/20 is not > 0.35.
SUCCESS_THRESHOLDS = np.arange(21) / 20.0  # (21,) IoU thresholds 0, 0.05, ..., 1
PRECISION_THRESHOLDS = np.arange(51, dtype=np.float64)  # (51,) CLE thresholds 0..50 px
PRECISION_AT = 20  # px: the precision score is the curve at this threshold
VOC_THRESHOLD = 0.5  # IoU above which a frame counts as a VOC success


class SequenceMetrics(NamedTuple):
    """OPE metrics of one sequence (or their mean over sequences, or a stack of them).

    With a leading batch axis ``(B, ...)`` when produced by :func:`batch_metrics`.
    """

    success: jax.Array  # (21,) float: fraction of evaluated frames with IoU > SUCCESS_THRESHOLDS
    precision: jax.Array  # (51,) float: fraction of evaluated frames with CLE <= 0..50 px
    auc: jax.Array  # () float: mean of ``success`` (the OTB "AUC")
    precision20: jax.Array  # () float: ``precision`` at 20 px
    mean_cle: jax.Array  # () float: mean center location error over evaluated frames, px
    voc: jax.Array  # () float: fraction of evaluated frames with IoU > 0.5
    num_frames: jax.Array  # () int32: evaluated frames (valid ground truth); summed in a mean


def valid_boxes(boxes):
    """Which boxes are usable: all finite and ``w > 0``, ``h > 0``.

    Args:
      boxes: (..., 4) float ``[x, y, w, h]``.
    Returns:
      (...) bool.
    """
    boxes = jnp.asarray(boxes)
    finite = jnp.all(jnp.isfinite(boxes), axis=-1)
    return finite & (boxes[..., 2] > 0) & (boxes[..., 3] > 0)


def fill_predictions(pred, gt):
    """Apply the OPE result rules: frame 0 takes the ground truth, and every later invalid result
    (NaN, ``w <= 0`` or ``h <= 0``) is replaced by the most recent valid one.

    Args:
      pred: (T, 4) float predicted ``[x, y, w, h]``, 0-based px.
      gt: (T, 4) float ground truth (only ``gt[0]`` is used).
    Returns:
      (T, 4) float, the boxes that are evaluated.
    """
    pred = jnp.asarray(pred)
    pred = pred.at[0].set(jnp.asarray(gt[0], pred.dtype))
    t = jnp.arange(pred.shape[0])
    ok = valid_boxes(pred).at[0].set(True)
    last_ok = jax.lax.cummax(jnp.where(ok, t, 0), axis=0)  # index of the latest valid result
    return pred[last_ok]


def overlap(a, b):
    """Continuous intersection over union with ``x2 = x + w``.

    Args:
      a, b: (..., 4) float ``[x, y, w, h]`` (broadcast against each other).
    Returns:
      (...) float IoU in [0, 1]; NaN where a box holds NaN.
    """
    a, b = jnp.asarray(a), jnp.asarray(b)
    a1, b1 = a[..., :2], b[..., :2]
    a2, b2 = a1 + a[..., 2:], b1 + b[..., 2:]
    # Areas from the same rounded corners as the intersection, so that identical boxes give
    # exactly 1 (in float32 (x + w) - x need not equal w).
    area_a = jnp.prod(a2 - a1, axis=-1)
    area_b = jnp.prod(b2 - b1, axis=-1)
    inter = jnp.prod(jnp.maximum(jnp.minimum(a2, b2) - jnp.maximum(a1, b1), 0), axis=-1)
    union = area_a + area_b - inter
    return inter / jnp.where(union > 0, union, 1)


def center_error(a, b):
    """Distance of the box centers ``(x + w / 2, y + h / 2)``.

    Args:
      a, b: (..., 4) float ``[x, y, w, h]``.
    Returns:
      (...) float, px.
    """
    a, b = jnp.asarray(a), jnp.asarray(b)
    d = (a[..., :2] + a[..., 2:] / 2) - (b[..., :2] + b[..., 2:] / 2)
    return jnp.sqrt(jnp.sum(d * d, axis=-1))


@jax.jit
def sequence_metrics(pred, gt) -> SequenceMetrics:
    """OPE metrics of one sequence.

    Args:
      pred: (T, 4) float predicted ``[x, y, w, h]``, 0-based px (row 0 is ignored: it is the
        ground truth by the protocol).
      gt: (T, 4) float ground truth; invalid rows (NaN, ``w <= 0``, ``h <= 0``) are left out.
    Returns:
      :class:`SequenceMetrics` in the float dtype of the inputs (float32 unless x64 is on). A
      sequence without a single valid ground-truth row gives zeros and ``num_frames == 0``.
    """
    pred = jnp.asarray(pred)
    gt = jnp.asarray(gt)
    if pred.shape != gt.shape or pred.ndim != 2 or pred.shape[-1] != 4:
        raise ValueError(f"pred and gt must both be (T, 4); got {pred.shape} and {gt.shape}")
    dtype = jnp.result_type(pred.dtype, gt.dtype, jnp.float32)
    pred, gt = pred.astype(dtype), gt.astype(dtype)
    evaluated = valid_boxes(gt)
    n = jnp.sum(evaluated)
    denom = jnp.maximum(n, 1).astype(dtype)
    filled = fill_predictions(pred, gt)
    iou = overlap(filled, gt)
    cle = center_error(filled, gt)

    def fraction(hit):  # hit: (T, K) bool -> (K,) fraction over evaluated frames
        return jnp.sum(jnp.where(evaluated[:, None], hit, False), axis=0) / denom

    success = fraction(iou[:, None] > jnp.asarray(SUCCESS_THRESHOLDS, dtype))
    precision = fraction(cle[:, None] <= jnp.asarray(PRECISION_THRESHOLDS, dtype))
    return SequenceMetrics(
        success=success,
        precision=precision,
        auc=jnp.mean(success),
        precision20=precision[PRECISION_AT],
        mean_cle=jnp.sum(jnp.where(evaluated, cle, 0)) / denom,
        voc=fraction((iou > VOC_THRESHOLD)[:, None])[0],
        num_frames=n.astype(jnp.int32),
    )


@jax.jit
def batch_metrics(preds, gts) -> SequenceMetrics:
    """:func:`sequence_metrics` vmapped over a batch.

    Args:
      preds, gts: (B, T, 4) float; pad shorter sequences with NaN ground-truth rows at the end
        (padding frames are then left out and change nothing).
    Returns:
      :class:`SequenceMetrics` with a leading ``(B,)`` axis on every field.
    """
    return jax.vmap(sequence_metrics)(preds, gts)


def mean_metrics(metrics: SequenceMetrics | Sequence[SequenceMetrics]) -> SequenceMetrics:
    """Mean over sequences: curves and scores averaged per sequence, frame counts summed.

    Args:
      metrics: a list of per-sequence :class:`SequenceMetrics`, or one with a leading ``(B,)``
        axis (from :func:`batch_metrics`).
    Returns:
      :class:`SequenceMetrics` without the batch axis.
    """
    if not isinstance(metrics, SequenceMetrics):
        metrics = list(metrics)
        if not metrics:
            raise ValueError("mean_metrics needs at least one sequence's metrics")
        metrics = jax.tree.map(lambda *xs: jnp.stack(xs), *metrics)
    mean = jax.tree.map(lambda x: jnp.mean(x, axis=0), metrics)
    return mean._replace(num_frames=jnp.sum(metrics.num_frames, axis=0).astype(jnp.int32))


def metrics_to_dict(metrics: SequenceMetrics) -> dict:
    """Plain Python numbers and lists (for JSON and tables) from unbatched metrics."""
    out = {}
    for name, value in metrics._asdict().items():
        value = np.asarray(value)
        if name == "num_frames":
            out[name] = int(value)
        elif value.ndim == 0:
            out[name] = float(value)
        else:
            out[name] = value.astype(float).tolist()
    return out


def metrics_from_dict(values: dict) -> SequenceMetrics:
    """The :class:`SequenceMetrics` of a :func:`metrics_to_dict` dict (e.g. read back from JSON).

    Raises ``ValueError`` naming missing or unknown fields and values of the wrong shape (a
    curve of the wrong length, a list for a score).
    """
    fields = SequenceMetrics._fields
    if set(values) != set(fields):
        missing, unknown = set(fields) - set(values), set(values) - set(fields)
        raise ValueError(f"metrics dict: missing fields {sorted(missing)}, unknown fields "
                         f"{sorted(unknown)}")
    shapes = {"success": np.shape(SUCCESS_THRESHOLDS), "precision": np.shape(PRECISION_THRESHOLDS)}
    out = {}
    for name in fields:
        try:
            value = np.asarray(values[name], np.int32 if name == "num_frames" else np.float32)
        except (TypeError, ValueError) as error:
            raise ValueError(f"metrics dict: {name} is not numeric: {error}") from None
        if value.shape != shapes.get(name, ()):
            raise ValueError(f"metrics dict: {name} has shape {value.shape}, expected "
                             f"{shapes.get(name, ())}")
        out[name] = jnp.asarray(value)
    return SequenceMetrics(**out)


__all__ = [
    "PRECISION_AT",
    "PRECISION_THRESHOLDS",
    "SUCCESS_THRESHOLDS",
    "SequenceMetrics",
    "VOC_THRESHOLD",
    "batch_metrics",
    "center_error",
    "fill_predictions",
    "mean_metrics",
    "metrics_from_dict",
    "metrics_to_dict",
    "overlap",
    "sequence_metrics",
]
