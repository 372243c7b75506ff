"""Evaluation reports: OTB-style success and precision plots (PNG), per-sequence tables
(Markdown and JSON) with FPS, and :func:`write_report` that writes them all into a folder.

Plots follow the OTB toolkit: one curve per method, the legend sorted by score and labelled
with the AUC (success plot) or the precision at 20 px (precision plot).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from jvtrack.evaluation import (
    PRECISION_AT,
    PRECISION_THRESHOLDS,
    SUCCESS_THRESHOLDS,
    SequenceMetrics,
    mean_metrics,
    metrics_to_dict,
)


class SequenceResult(NamedTuple):
    """One method's result on one sequence."""

    name: str  # sequence name
    boxes: np.ndarray  # (T, 4) float predicted [x, y, w, h], 0-based px
    gt: np.ndarray  # (T, 4) float ground truth (NaN rows: not annotated)
    metrics: SequenceMetrics  # unbatched, from jvtrack.evaluation.sequence_metrics(boxes, gt)
    fps: float  # tracking frames per second; NaN when not timed

    @property
    def frames(self) -> int:
        """Frames tracked (may exceed ``metrics.num_frames``, the evaluated ones)."""
        return int(np.shape(self.boxes)[0])

    @property
    def seconds(self) -> float:
        """Tracking time in s (``frames / fps``; NaN when not timed)."""
        return self.frames / self.fps if self.fps > 0 else math.nan


class ReportFiles(NamedTuple):
    success_plot: Path  # success.png
    precision_plot: Path  # precision.png
    table_markdown: Path  # metrics.md
    table_json: Path  # metrics.json


def _mean_fps(results: Sequence[SequenceResult]) -> float:
    """All frames over all seconds (NaN when any sequence was not timed)."""
    seconds = sum(r.seconds for r in results)
    return sum(r.frames for r in results) / seconds if seconds > 0 else math.nan


def _row(metrics: SequenceMetrics, frames: int, seconds: float, fps: float) -> dict:
    d = metrics_to_dict(metrics)
    return {
        "frames": frames,
        "evaluated_frames": d["num_frames"],
        "auc": d["auc"],
        "precision20": d["precision20"],
        "mean_cle": d["mean_cle"],
        "voc": d["voc"],
        "fps": fps,
        "seconds": seconds,
        "success": d["success"],
        "precision": d["precision"],
    }


def summary(results: dict[str, Sequence[SequenceResult]]) -> dict:
    """Plain-Python summary (what :func:`write_report` stores as JSON).

    Args:
      results: ``{method: [SequenceResult per sequence]}``.
    Returns:
      ``{method: {"sequences": {name: row}, "mean": row}}`` where a row holds frames,
      evaluated_frames, auc, precision20, mean_cle (px), voc, fps, seconds, and the success (21)
      and precision (51) curves; the mean row averages the per-sequence curves and scores, sums
      frames and seconds, and has the aggregate FPS (all frames / all seconds).
    """
    out = {}
    for method, rows in results.items():
        if not rows:
            raise ValueError(f"method {method!r} has no sequence results")
        mean = mean_metrics([r.metrics for r in rows])
        out[method] = {
            "sequences": {r.name: _row(r.metrics, r.frames, r.seconds, r.fps) for r in rows},
            "mean": _row(
                mean, sum(r.frames for r in rows), sum(r.seconds for r in rows), _mean_fps(rows)
            ),
        }
    return out


def _fmt(value: float, digits: int) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def markdown_table(results: dict[str, Sequence[SequenceResult]]) -> str:
    """Markdown: one table per method (a row per sequence plus the mean row), then the means of
    all methods side by side.

    Columns: frames, AUC, precision@20, mean CLE (px), VOC, FPS.
    """
    data = summary(results)
    head = (
        "| sequence | frames | AUC | precision@20 | mean CLE (px) | VOC | FPS |\n"
        "|---|---:|---:|---:|---:|---:|---:|"
    )

    def line(name, row):
        return (
            f"| {name} | {row['evaluated_frames']} | {_fmt(row['auc'], 3)} | "
            f"{_fmt(row['precision20'], 3)} | "
            f"{_fmt(row['mean_cle'], 1)} | {_fmt(row['voc'], 3)} | {_fmt(row['fps'], 1)} |"
        )

    parts = []
    for method, entry in data.items():
        rows = [line(name, row) for name, row in entry["sequences"].items()]
        rows.append(line("**mean**", entry["mean"]))
        parts.append(f"### {method}\n\n{head}\n" + "\n".join(rows))
    if len(data) > 1:
        rows = [line(method, entry["mean"]) for method, entry in data.items()]
        parts.append(
            "### mean over sequences\n\n"
            + head.replace("sequence", "method", 1)
            + "\n"
            + "\n".join(rows)
        )
    return "\n\n".join(parts) + "\n"


def figure(*, figsize=(5.5, 4.5), dpi: int = 100):
    """A bare :class:`matplotlib.figure.Figure` (``figsize`` inches): ``savefig`` renders it with
    the Agg canvas, so pyplot's backend (a notebook's) is left alone. The one way this package
    plots."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, dpi=dpi)


def _plot(
    path: Path,
    x,
    curves: dict[str, tuple[np.ndarray, float]],
    *,
    xlabel,
    ylabel,
    title,
    xlim,
    legend,
) -> Path:
    fig = figure()
    ax = fig.add_subplot()
    for label, (curve, score) in sorted(curves.items(), key=lambda kv: -kv[1][1]):
        ax.plot(x, curve, linewidth=2, label=f"{label} [{score:.3f}]")
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title, xlim=xlim, ylim=(0, 1.0))
    ax.grid(True, alpha=0.3)
    ax.legend(loc=legend, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def plot_success(
    path, metrics: dict[str, SequenceMetrics], *, title="Success plots of OPE"
) -> Path:
    """Success plot: fraction of frames with IoU > threshold, one curve per method.

    Args:
      path: PNG file to write.
      metrics: ``{method: SequenceMetrics}`` (one sequence's, or a mean over sequences).
    Returns:
      the path written.
    """
    curves = {m: (np.asarray(v.success), float(v.auc)) for m, v in metrics.items()}
    return _plot(
        Path(path),
        SUCCESS_THRESHOLDS,
        curves,
        xlabel="Overlap threshold",
        ylabel="Success rate",
        title=title,
        xlim=(0, 1),
        legend="lower left",
    )


def plot_precision(
    path, metrics: dict[str, SequenceMetrics], *, title="Precision plots of OPE"
) -> Path:
    """Precision plot: fraction of frames with center error <= threshold (0..50 px), one curve per
    method, labelled with the precision at 20 px.

    Args:
      path: PNG file to write.
      metrics: ``{method: SequenceMetrics}``.
    Returns:
      the path written.
    """
    curves = {
        m: (np.asarray(v.precision), float(v.precision[PRECISION_AT])) for m, v in metrics.items()
    }
    return _plot(
        Path(path),
        PRECISION_THRESHOLDS,
        curves,
        xlabel="Location error threshold (px)",
        ylabel="Precision",
        title=title,
        xlim=(0, 50),
        legend="lower right",
    )


def _finite_or_none(obj):
    """NaN and infinities become None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite_or_none(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_report(
    out_dir, results: dict[str, Sequence[SequenceResult]], *, title: str = ""
) -> ReportFiles:
    """Write success.png, precision.png (mean curves over the sequences), metrics.md and
    metrics.json (see :func:`summary`; NaN, e.g. an untimed FPS, is stored as null) into
    ``out_dir`` (created if needed).

    Args:
      out_dir: output folder.
      results: ``{method: [SequenceResult per sequence]}``.
      title: optional prefix of the plot titles (e.g. the data set name).
    Returns:
      :class:`ReportFiles` with the four paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    means = {method: mean_metrics([r.metrics for r in rows]) for method, rows in results.items()}
    prefix = f"{title}: " if title else ""
    files = ReportFiles(
        out / "success.png", out / "precision.png", out / "metrics.md", out / "metrics.json"
    )
    plot_success(files.success_plot, means, title=f"{prefix}Success plots of OPE")
    plot_precision(files.precision_plot, means, title=f"{prefix}Precision plots of OPE")
    files.table_markdown.write_text(markdown_table(results))
    files.table_json.write_text(
        json.dumps(_finite_or_none(summary(results)), indent=2, allow_nan=False)
    )
    return files


__all__ = [
    "ReportFiles",
    "SequenceResult",
    "markdown_table",
    "plot_precision",
    "plot_success",
    "summary",
    "write_report",
]
