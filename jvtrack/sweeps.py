"""Hyper-parameter sweeps: a grid of numeric tracker parameters over sequences, vmapped.

A tracker's numeric parameters are a pytree of float arrays (``VoteParams``, ``ColorParams``).
:func:`param_grid` stacks every combination of the given values into one pytree with a leading
``(P,)`` axis; :func:`sweep` runs :func:`jvtrack.trackers.driver.track_batch` and the OPE
metrics of :mod:`jvtrack.evaluation` under one ``jax.vmap`` over that axis, for a padded batch
of sequences, in one compiled call. Sequences are grouped into padded batches of similar size
(so a long small sequence does not pad a short large one into gigabytes); each group is one
call, and the groups run in threads on all cores (as :func:`jvtrack.track_many`).
:func:`write_sweep` writes the table (Markdown and JSON) and a plot of AUC per setting.
"""
from __future__ import annotations

import concurrent.futures
import functools
import itertools
import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack import evaluation, evaluation_report
from jvtrack import sequences as sequences_io
from jvtrack.api import Method, thread_count, tracker_options
from jvtrack.trackers import driver

BATCH_BYTES = 1 << 30  # most padded frame bytes in one call
PAD_WASTE = 1.5  # a group's padded frames may be at most this many times its real frames


class SweepResult(NamedTuple):
    """AUC and precision of every setting on every sequence."""

    method: str  # the tracker's name (Tracker.name)
    names: tuple[str, ...]  # (B,) sequence names
    settings: tuple[dict, ...]  # (P,) {parameter name: value} of each setting
    auc: np.ndarray  # (P, B) float64 OPE AUC
    precision20: np.ndarray  # (P, B) float64 precision at 20 px

    @property
    def mean_auc(self) -> np.ndarray:
        """(P,) mean AUC over the sequences."""
        return self.auc.mean(axis=1)


def param_grid(params: Any, grid: dict[str, Sequence[float]]) -> tuple[Any, tuple[dict, ...]]:
    """Every combination of ``grid``'s values on top of ``params``, stacked.

    Args:
      params: a params NamedTuple of () float arrays (e.g. the tracker's defaults).
      grid: {field name: values}; the last name varies fastest.
    Returns:
      ``(stacked, settings)``: the params pytree with a leading ``(P,)`` axis on every field,
      ``P = prod(len(values))``, and the (P,) tuple of {name: value} dicts.
    Raises:
      ValueError: an unknown field name or an empty value list.
    """
    fields = getattr(params, "_fields", None)
    if fields is None:
        raise ValueError(f"params must be a NamedTuple of arrays, got {type(params).__name__}")
    for name, values in grid.items():
        if name not in fields:
            raise ValueError(f"unknown parameter {name!r} of {type(params).__name__}; "
                             f"choose from {', '.join(fields)}")
        if len(values) == 0:
            raise ValueError(f"parameter {name!r}: no values given")
    names = list(grid)
    combos = list(itertools.product(*(list(map(float, grid[n])) for n in names))) or [()]
    settings = tuple(dict(zip(names, c)) for c in combos)
    stacked = {}
    for field in fields:
        default = jnp.asarray(getattr(params, field))
        shape = (len(settings),) + default.shape
        if field in grid:
            column = [s[field] for s in settings]
            stacked[field] = jnp.asarray(column, default.dtype).reshape(shape)
        else:
            stacked[field] = jnp.broadcast_to(default, shape)
    return type(params)(**stacked), settings


@functools.partial(jax.jit, static_argnames=("tracker", "config"))
def sweep_batch(tracker, frames, boxes, gts, lengths, image_hws, *, config, params, weights=None):
    """Track a padded batch under every setting and evaluate it, in one call.

    Args:
      tracker: a :class:`~jvtrack.trackers.driver.Tracker` (static).
      frames: (B, T, H, W, 3) uint8, zero-padded.
      boxes: (B, 4) float32 first-frame boxes.
      gts: (B, T, 4) float32 ground truth, NaN rows on padding frames.
      lengths: (B,) int32 real frame counts; image_hws: (B, 2) int32 real ``[h, w]``.
      config: the tracker's static configuration.
      params: the tracker's params pytree with a leading (P,) axis (vmapped).
      weights: the tracker's weights pytree (or None), shared by every setting (not vmapped).
    Returns:
      :class:`jvtrack.evaluation.SequenceMetrics` with leading axes (P, B).
    """
    def one(p):
        out = driver.track_batch(tracker, frames, boxes, lengths, image_hws, config=config,
                                 params=p, weights=weights)
        pred = jnp.concatenate([boxes[:, None, :], out.box], axis=1)
        return evaluation.batch_metrics(pred, gts)

    return jax.vmap(one)(params)


def _groups(shapes: list[tuple[int, int, int]], budget: int) -> list[list[int]]:
    """Indices of sequences (T, H, W) grouped into padded batches (greedy, largest first)."""
    order = sorted(range(len(shapes)), key=lambda i: -np.prod(shapes[i]))
    groups: list[list[int]] = []
    for i in order:
        for g in groups:
            members = g + [i]
            pad = np.max([shapes[j] for j in members], axis=0)
            padded = len(members) * int(np.prod(pad))
            real = sum(int(np.prod(shapes[j])) for j in members)
            if padded * 3 <= budget and padded <= PAD_WASTE * real:
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


def pad_batch(frame_list: Sequence[np.ndarray], box_list: Sequence[np.ndarray]
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Zero-pad sequences to one batch for :func:`jvtrack.trackers.driver.track_batch`.

    Args:
      frame_list: B arrays (T_i, H_i, W_i, 3) uint8; box_list: B ground-truth arrays (T_i, 4).
    Returns:
      ``(frames (B, T, H, W, 3) uint8, gts (B, T, 4) float32 NaN-padded, lengths (B,) int32,
      image_hws (B, 2) int32)`` with T, H, W the largest of the batch.
    """
    t = max(f.shape[0] for f in frame_list)
    h = max(f.shape[1] for f in frame_list)
    w = max(f.shape[2] for f in frame_list)
    frames = np.zeros((len(frame_list), t, h, w, 3), np.uint8)
    gts = np.full((len(frame_list), t, 4), np.nan, np.float32)
    for i, (f, b) in enumerate(zip(frame_list, box_list)):
        frames[i, :f.shape[0], :f.shape[1], :f.shape[2]] = f
        gts[i, :b.shape[0]] = b
    lengths = np.array([f.shape[0] for f in frame_list], np.int32)
    hws = np.array([f.shape[1:3] for f in frame_list], np.int32)
    return frames, gts, lengths, hws


def sweep(seqs: Iterable[sequences_io.Sequence | tuple[str, np.ndarray, np.ndarray]],
          grid: dict[str, Sequence[float]], *, method: Method = "color", config: Any = None,
          params: Any = None, weights: Any = None, batch_bytes: int = BATCH_BYTES,
          workers: int | None = None) -> SweepResult:
    """AUC of every combination of parameter values on every sequence.

    Args:
      seqs: :class:`jvtrack.sequences.Sequence` objects, or ``(name, frames, boxes)`` tuples
        with frames (T, H, W, 3) uint8 RGB and boxes (T, 4) float ground truth (row 0 = the
        first box; NaN rows are not evaluated).
      grid: {params field: values} (see :func:`param_grid`); ``{}`` runs the defaults once.
      method: a name from :data:`jvtrack.trackers.METHODS` or a
        :class:`~jvtrack.trackers.driver.Tracker`, as for :func:`jvtrack.track`.
      config: static tracker configuration (default: the tracker's default).
      params: params the grid starts from (default: the tracker's defaults).
      weights: the tracker's weights (default: its ``load_weights()``, or None), not swept.
      batch_bytes: most padded frame bytes per compiled call.
      workers: groups run at once in threads (default: the usable cores + 1; each holds its
        padded frames, up to ``batch_bytes``).
    Returns:
      :class:`SweepResult`.
    """
    tracker, options = tracker_options(method, config, params, weights)
    stacked, settings = param_grid(options["params"], grid)
    items = []
    for s in seqs:
        if isinstance(s, sequences_io.Sequence):
            items.append((s.name, sequences_io.load_frames(s), np.asarray(s.boxes, np.float32)))
        else:
            name, frames, boxes = s
            items.append((str(name), np.asarray(frames, np.uint8), np.asarray(boxes, np.float32)))
    if not items:
        raise ValueError("sweep: no sequences given")
    for name, frames, boxes in items:
        if (frames.ndim != 4 or frames.shape[-1] != 3 or frames.shape[0] != boxes.shape[0]
                or frames.shape[0] < 2):
            raise ValueError(f"sweep: sequence {name!r}: frames {frames.shape} and boxes "
                             f"{boxes.shape} do not match (need (T, H, W, 3) and (T, 4), T >= 2)")
    workers = thread_count(workers=workers)

    def run(group):
        frames, gts, lengths, hws = pad_batch([items[i][1] for i in group],
                                              [items[i][2] for i in group])
        metrics = sweep_batch(tracker, frames, jnp.asarray(gts[:, 0]), gts, lengths, hws,
                              config=options["config"], params=stacked,
                              weights=options["weights"])
        return np.asarray(metrics.auc), np.asarray(metrics.precision20)

    auc = np.zeros((len(settings), len(items)))
    prec = np.zeros_like(auc)
    groups = _groups([f.shape[:3] for _, f, _ in items], batch_bytes)
    with concurrent.futures.ThreadPoolExecutor(min(workers, len(groups))) as pool:
        for group, (a, p) in zip(groups, pool.map(run, groups)):
            auc[:, group], prec[:, group] = a, p
    return SweepResult(tracker.name, tuple(n for n, _, _ in items), settings, auc, prec)


def _setting_label(setting: dict) -> str:
    return ", ".join(f"{k}={v:g}" for k, v in setting.items()) or "defaults"


def markdown_table(result: SweepResult) -> str:
    """AUC per setting (rows) and sequence (columns), with the mean; best mean in bold."""
    head = ["setting", *result.names, "mean AUC"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    best = int(np.argmax(result.mean_auc))
    for p, setting in enumerate(result.settings):
        mean = f"{result.mean_auc[p]:.3f}"
        cells = [_setting_label(setting), *(f"{a:.3f}" for a in result.auc[p]),
                 f"**{mean}**" if p == best else mean]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_sweep(result: SweepResult, out_dir) -> dict[str, Path]:
    """Write ``sweep.md``, ``sweep.json`` and ``sweep.png`` (AUC per setting) into ``out_dir``.

    Returns:
      {"markdown", "json", "plot"}: the paths written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"markdown": out / "sweep.md", "json": out / "sweep.json", "plot": out / "sweep.png"}
    paths["markdown"].write_text(f"# {result.method} sweep: OPE AUC\n\n{markdown_table(result)}\n")
    paths["json"].write_text(json.dumps({
        "method": result.method,
        "sequences": list(result.names),
        "settings": [dict(s) for s in result.settings],
        "auc": result.auc.tolist(),
        "precision20": result.precision20.tolist(),
        "mean_auc": result.mean_auc.tolist(),
    }, indent=1))
    fig = evaluation_report.figure(figsize=(max(6.0, 0.45 * len(result.settings) + 3), 4.5))
    ax = fig.add_subplot()
    x = np.arange(len(result.settings))
    for b, name in enumerate(result.names):
        ax.plot(x, result.auc[:, b], "o-", alpha=0.45, lw=1, label=name)
    ax.plot(x, result.mean_auc, "ks-", lw=2.5, label="mean")
    ax.set_xticks(x, [_setting_label(s) for s in result.settings], rotation=60, ha="right",
                  fontsize=7)
    ax.set_ylabel("AUC (OPE success)")
    ax.set_ylim(0, 1)
    ax.set_title(f"{result.method}: AUC per setting")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(paths["plot"], dpi=110)
    return paths


__all__ = [
    "SweepResult",
    "markdown_table",
    "param_grid",
    "sweep",
    "sweep_batch",
    "write_sweep",
]
