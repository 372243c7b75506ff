"""OTB's robustness protocols: temporal (TRE) and spatial (SRE) robustness evaluation.

Wu, Lim and Yang, "Online Object Tracking: A Benchmark" (CVPR 2013) and "Object Tracking
Benchmark" (TPAMI 2015). Where the papers' text is short, this follows the benchmark's own
toolkit (``splitSeqTRE``, ``shiftInitBB``, ``perfPlot``), checked line by line; the reading:

Start frames (the toolkit's ``splitSeqTRE``). A frame may start a run when its ground truth is
valid (finite, ``w > 0``, ``h > 0``) and its top-left corner is inside the toolkit's 1-based
range (``x > -1``, ``y > -1`` here, 0-based), and it leaves at least ``min_length = 20``
frames (itself included). With ``e`` such candidates ``c_0 < ... < c_{e-1}`` (frames of valid
ground truth only, in order), TRE's ``n = 20`` runs start at ``c_p`` for
``p = floor(k * e / (n - 1))``, ``k = 0..n-2``, and ``p = e - 1`` (the toolkit's
``[floor(1:e/(n-1):e) e]``, 0-based). Fewer than ``n`` candidates is an error (the toolkit
would start runs twice). The toolkit also drops starts listed in per-sequence ``initOmit``
files (occlusion, out of view); there are no such lists here, so only invalid ground truth
keeps a frame from starting a run. OPE and SRE start at ``c_0`` (the toolkit's first segment;
frame 0 whenever its ground truth is valid).

Perturbed boxes (``shiftInitBB``, in this order, on the toolkit's 1-based ``x + 1, y + 1``,
with MATLAB's rounding, half away from zero):

- ``left``, ``right``, ``up``, ``down``: ``x -/+ ceil(0.1 w)``, ``y -/+ ceil(0.1 h)``, size
  kept (the 4 center shifts);
- ``top_left``, ``top_right``, ``bottom_left``, ``bottom_right``: the named corner moves out
  by ``round(0.1 w)``, ``round(0.1 h)`` and the opposite corner stays (the 4 "corner shifts":
  the box grows to about 1.1 w x 1.1 h, its center moves by 5 %);
- ``scale_0.8`` .. ``scale_1.2``: ``round([cx - s w / 2, cy - s h / 2, s w, s h])`` about the
  toolkit's center ``cx = x + w / 2``, ``cy = y + h / 2``;

then clipped to the image as the toolkit does: ``x, y`` at least the first pixel (size kept),
then ``w``, ``h`` cut so the box ends at the last pixel. Boxes come back 0-based.

Scoring (``perfPlot``, ``calcSeqErrRobust``). Each run is scored as one OPE on its own frames
(:func:`jvtrack.evaluation.sequence_metrics`: its first frame takes the ground truth, so an SRE
run's first frame is scored with the true box, not the perturbed one). Per sequence, the runs
are pooled frame by frame: the success and precision curves are the successful frames of all
runs over the evaluated frames of all runs (a long TRE run weighs more than a short one), the
AUC is the mean of the pooled success curve. Over sequences, as for OPE, each sequence weighs
the same (:func:`jvtrack.evaluation.mean_metrics`). One difference from the toolkit, kept
from jvtrack's OPE: frames with invalid ground truth are left out of the counts (the toolkit
counts them as failures in the denominator). The toolkit's commented-out rescaling of scaled
SRE results is not applied (it is off in the released toolkit too). The reading, and how the
streamed runs were checked against whole-array ones: decision record "OTB's TRE and SRE: the
toolkit's reading (jvtrack.robustness)".
"""

from __future__ import annotations

import concurrent.futures
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import numpy as np

from jvtrack import api, evaluation

PROTOCOLS = ("OPE", "TRE", "SRE")
TRE_SEGMENTS = 20  # runs per sequence in TRE
TRE_MIN_LENGTH = 20  # frames a TRE run must have at least (the toolkit's minNum)
SRE_SHIFTS = ("left", "right", "up", "down", "top_left", "top_right", "bottom_left",
              "bottom_right", "scale_0.8", "scale_0.9", "scale_1.1", "scale_1.2")
SHIFT = 0.1  # SRE shift, fraction of the box size
SCALES = (0.8, 0.9, 1.1, 1.2)  # SRE scalings of the box size about its center


class Runs(NamedTuple):
    """The runs of one protocol on one sequence: where each starts and its first box."""

    protocol: str
    starts: np.ndarray  # (R,) int64 first frame of each run, 0-based
    boxes: np.ndarray  # (R, 4) float64 box each run is initialized with [x, y, w, h], 0-based


def _matlab_round(v):
    """MATLAB's ``round``: half away from zero."""
    return np.sign(v) * np.floor(np.abs(v) + 0.5)


def start_candidates(gt, *, min_length: int = TRE_MIN_LENGTH) -> np.ndarray:
    """Frames that may start a run (see the module docstring).

    Args:
      gt: (T, 4) ground truth ``[x, y, w, h]``, 0-based px; NaN rows are not annotated.
    Returns:
      (e,) int64 frame indices in increasing order (possibly empty).
    """
    gt = np.asarray(gt, np.float64)
    if gt.ndim != 2 or gt.shape[1] != 4:
        raise ValueError(f"ground truth must be (T, 4) [x, y, w, h], got shape {gt.shape}")
    if min_length < 1:
        raise ValueError(f"min_length must be >= 1, got {min_length}")
    with np.errstate(invalid="ignore"):
        ok = np.asarray(evaluation.valid_boxes(gt)) & (gt[:, 0] > -1) & (gt[:, 1] > -1)
    t = np.arange(len(gt))
    return t[ok & (len(gt) - t >= min_length)]


def tre_starts(num_frames: int, *, segments: int = TRE_SEGMENTS, min_length: int = TRE_MIN_LENGTH,
               gt=None) -> np.ndarray:
    """TRE's start frames of a sequence of ``num_frames`` frames.

    Args:
      num_frames: T, frames in the sequence.
      segments: n, runs (OTB: 20).
      min_length: frames each run has at least (OTB: 20).
      gt: optional (T, 4) ground truth; frames whose box is invalid cannot start a run (default:
        every frame can).
    Returns:
      (n,) int64 start frames, 0-based, strictly increasing; the first is the first candidate.
    Raises:
      ValueError: fewer than ``segments`` frames can start a run.
    """
    if segments < 2:
        raise ValueError(f"TRE needs segments >= 2, got {segments}")
    if gt is None:
        gt = np.tile([0.0, 0.0, 1.0, 1.0], (int(num_frames), 1))
    gt = np.asarray(gt, np.float64)
    if gt.shape[:1] != (num_frames,):
        raise ValueError(f"ground truth has {gt.shape[0]} rows for {num_frames} frames")
    candidates = start_candidates(gt, min_length=min_length)
    e = len(candidates)
    if e < segments:
        raise ValueError(f"TRE needs {segments} start frames with valid ground truth that leave "
                         f">= {min_length} frames; a sequence of {num_frames} frames has {e}")
    positions = [k * e // (segments - 1) for k in range(segments - 1)] + [e - 1]
    return candidates[positions]


def sre_boxes(box, *, image_hw=None) -> np.ndarray:
    """SRE's 12 perturbations of a first box, in :data:`SRE_SHIFTS` order.

    Args:
      box: (4,) ``[x, y, w, h]``, 0-based px, finite, ``w > 0``, ``h > 0``.
      image_hw: optional ``(height, width)``: clip as the toolkit does (default: no clipping).
    Returns:
      (12, 4) float64 boxes ``[x, y, w, h]``, 0-based px.
    """
    b = np.asarray(box, np.float64)
    if b.shape != (4,) or not np.all(np.isfinite(b)) or b[2] <= 0 or b[3] <= 0:
        raise ValueError(f"SRE needs a box [x, y, w, h] of 4 finite numbers with w, h > 0, got "
                         f"{np.asarray(box).tolist()}")
    x, y, w, h = b[0] + 1, b[1] + 1, b[2], b[3]  # the toolkit's 1-based box
    right, bottom = x + w - 1, y + h - 1  # its last column and row
    dx, dy = np.ceil(SHIFT * w), np.ceil(SHIFT * h)
    cx, cy = x + w / 2, y + h / 2
    out = [[x - dx, y, w, h], [x + dx, y, w, h], [x, y - dy, w, h], [x, y + dy, w, h]]
    for sx, sy in ((-1, -1), (1, -1), (-1, 1), (1, 1)):  # the corner that moves out
        x0 = _matlab_round(x - SHIFT * w) if sx < 0 else x
        y0 = _matlab_round(y - SHIFT * h) if sy < 0 else y
        x1 = _matlab_round(right + SHIFT * w) if sx > 0 else right
        y1 = _matlab_round(bottom + SHIFT * h) if sy > 0 else bottom
        out.append([x0, y0, x1 - x0 + 1, y1 - y0 + 1])
    for s in SCALES:
        sw, sh = s * w, s * h
        out.append(list(_matlab_round(np.array([cx - sw / 2, cy - sh / 2, sw, sh]))))
    out = np.array(out)
    if image_hw is not None:
        height, width = (float(v) for v in image_hw)
        out[:, :2] = np.maximum(out[:, :2], 1)
        out[:, 2] = np.where(out[:, 0] + out[:, 2] - 1 > width, width - out[:, 0] + 1, out[:, 2])
        out[:, 3] = np.where(out[:, 1] + out[:, 3] - 1 > height, height - out[:, 1] + 1,
                             out[:, 3])
    out[:, :2] -= 1
    return out


def protocol_runs(protocol: str, gt, *, image_hw=None, segments: int = TRE_SEGMENTS,
                  min_length: int = TRE_MIN_LENGTH) -> Runs:
    """The runs of ``protocol`` ("OPE", "TRE" or "SRE") on a sequence with ground truth ``gt``
    (T, 4); ``image_hw`` clips SRE's boxes. OPE's one run and SRE's 12 start at the first
    candidate start frame; each TRE run starts with its frame's ground truth."""
    gt = np.asarray(gt, np.float64)
    if protocol == "TRE":
        starts = tre_starts(len(gt), segments=segments, min_length=min_length, gt=gt)
        return Runs(protocol, starts, gt[starts])
    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; choose one of {', '.join(PROTOCOLS)}")
    candidates = start_candidates(gt, min_length=min(min_length, len(gt)))
    if len(candidates) == 0:
        raise ValueError(f"{protocol} needs a frame with valid ground truth; there is none")
    first = candidates[0]
    if protocol == "OPE":
        return Runs(protocol, np.array([first]), gt[first][None])
    boxes = sre_boxes(gt[first], image_hw=image_hw)
    return Runs(protocol, np.full(len(boxes), first), boxes)


def score_runs(gt, runs: Runs, predictions: Sequence[np.ndarray]) -> evaluation.SequenceMetrics:
    """Each run scored as an OPE on its own frames.

    Args:
      gt: (T, 4) ground truth of the sequence.
      runs: the :class:`Runs` the predictions come from.
      predictions: R arrays (T - start_r, 4), run r's boxes from its start frame to the end.
    Returns:
      :class:`jvtrack.evaluation.SequenceMetrics` with a leading (R,) axis (one compiled
      :func:`jvtrack.evaluation.batch_metrics` call: runs are NaN-padded to T frames).
    """
    gt = np.asarray(gt, np.float64)
    if len(predictions) != len(runs.starts):
        raise ValueError(f"{len(runs.starts)} runs but {len(predictions)} predictions")
    preds = np.full((len(predictions), *gt.shape), np.nan, np.float32)
    gts = np.full_like(preds, np.nan)
    for r, (s, p) in enumerate(zip(runs.starts.tolist(), predictions)):
        p = np.asarray(p)
        if p.shape != (len(gt) - s, 4):
            raise ValueError(f"run {r} starts at frame {s} of {len(gt)}: expected "
                             f"{(len(gt) - s, 4)} boxes, got {p.shape}")
        preds[r, : len(p)] = p
        gts[r, : len(p)] = gt[s:]
    return evaluation.batch_metrics(preds, gts)


def pool_runs(metrics: evaluation.SequenceMetrics) -> evaluation.SequenceMetrics:
    """One sequence's score from its runs' (R,)-batched metrics, frames pooled over runs as
    OTB's ``perfPlot`` does: curves, CLE and VOC weighted by each run's evaluated frames, the
    AUC the mean of the pooled success curve, ``num_frames`` summed."""
    n = np.asarray(metrics.num_frames, np.float64)
    total = max(n.sum(), 1.0)

    def pooled(x):
        x = np.asarray(x, np.float64)
        return np.tensordot(n, x, axes=1) / total

    success = pooled(metrics.success)
    precision = pooled(metrics.precision)
    return evaluation.SequenceMetrics(
        success=success, precision=precision, auc=np.float64(success.mean()),
        precision20=precision[evaluation.PRECISION_AT], mean_cle=pooled(metrics.mean_cle),
        voc=pooled(metrics.voc), num_frames=np.int32(n.sum()))


def track_runs(frames: np.ndarray, runs: Runs, *, method: str = "color", config=None,
               params=None, weights=None, workers: int | None = None) -> list[np.ndarray]:
    """Track every run of ``runs`` on one sequence with a jvtrack tracker.

    Each run is :func:`jvtrack.track` on the stream ``frames[start:]`` in one of ``workers``
    threads (default :func:`jvtrack.api.thread_count`), longest first, as
    :func:`jvtrack.track_many` does; streamed in fixed chunks so that runs of every length share
    one compiled function per frame size (an array per run would compile once per length).

    Args:
      frames: (T, H, W, 3) uint8 RGB.
      runs: from :func:`protocol_runs`.
      method, config, params, weights: as for :func:`jvtrack.track` (shared by all runs).
    Returns:
      R arrays (T - start_r, 4) float32 boxes, each starting with its run's box.
    """
    api.check_frames(frames)
    for r, b in enumerate(runs.boxes):
        api.check_box(b, frames.shape[1:3], what=f"{runs.protocol} run {r} box")
    _, options = api.tracker_options(method, config, params, weights)  # weights loaded once
    options["method"] = method
    order = np.argsort(runs.starts, kind="stable")  # longest first
    workers = min(api.thread_count(workers=workers), len(order))
    pool = concurrent.futures.ThreadPoolExecutor(workers)
    try:
        futures = {r: pool.submit(api.track, iter(frames[runs.starts[r]:]), runs.boxes[r],
                                  **options) for r in order}
        return [futures[r].result() for r in range(len(runs.starts))]
    finally:  # on an error or an interrupt, runs not yet started are dropped
        pool.shutdown(wait=True, cancel_futures=True)


def cluster_runs(runs: Runs, *, key: str, sequence: int, setting: int) -> list:
    """The :class:`jvtrack.distributed.Run` of each run of ``runs`` for a Ray cluster, tracked
    as :func:`track_runs` tracks it (a stream from its start frame), named ``f"{key}/{r}"``.

    Args:
      key: names the (sequence, tracker, protocol), e.g. ``"Girl/color/TRE"``.
      sequence, setting: the indices the cluster's sequences and settings have them at.
    """
    from jvtrack import distributed

    return [distributed.Run(f"{key}/{r}", sequence, setting, int(s), tuple(map(float, b)),
                            "stream") for r, (s, b) in enumerate(zip(runs.starts, runs.boxes))]


def evaluate(protocol: str, frames: np.ndarray, gt, *, method: str = "color",
             track: Callable | None = None, segments: int = TRE_SEGMENTS,
             min_length: int = TRE_MIN_LENGTH, **options):
    """One protocol on one sequence.

    Args:
      protocol: "OPE", "TRE" or "SRE".
      frames: (T, H, W, 3) uint8 RGB; gt: (T, 4) ground truth, 0-based px.
      method, options (config, params, weights, workers): the jvtrack tracker
        (:func:`track_runs`), unless ``track`` is given: ``track(frames, runs) -> predictions``
        for any other tracker (R arrays (T - start_r, 4)).
    Returns:
      ``(runs, per_run, pooled)``: the :class:`Runs`, the (R,)-batched per-run metrics and the
      sequence's pooled :class:`jvtrack.evaluation.SequenceMetrics` (:func:`pool_runs`).
    """
    gt = np.asarray(gt, np.float64)
    if frames.shape[0] != len(gt):
        raise ValueError(f"{frames.shape[0]} frames but {len(gt)} ground-truth rows")
    runs = protocol_runs(protocol, gt, image_hw=frames.shape[1:3], segments=segments,
                         min_length=min_length)
    if track is None:
        predictions = track_runs(frames, runs, method=method, **options)
    else:
        predictions = track(frames, runs)
    per_run = jax.tree.map(np.asarray, score_runs(gt, runs, predictions))
    return runs, per_run, pool_runs(per_run)


__all__ = [
    "PROTOCOLS",
    "Runs",
    "SRE_SHIFTS",
    "TRE_MIN_LENGTH",
    "TRE_SEGMENTS",
    "cluster_runs",
    "evaluate",
    "pool_runs",
    "protocol_runs",
    "score_runs",
    "sre_boxes",
    "start_candidates",
    "track_runs",
    "tre_starts",
]
