"""Hyper-parameter sweeps: a grid of numeric tracker parameters over sequences.

A tracker's numeric parameters are a pytree of () float arrays (``VoteParams``, ``ColorParams``).
:func:`param_grid` builds the params of every combination of the given values; :func:`sweep`
tracks every sequence under every setting with :func:`jvtrack.track` itself, in threads on all
cores (as :func:`jvtrack.track_many`), and scores each run with the OPE metrics of
:mod:`jvtrack.evaluation` as ``jvtrack eval`` does. A setting's boxes are therefore exactly the
boxes ``track`` gives with that setting, and its scores ``eval``'s. The params are traced
arguments of the compiled step, so every setting shares one compile per frame shape.

The grid is not a ``vmap`` over settings: on XLA:CPU a batched step is another program, whose
reductions may be handed to other kernels (YNNPACK's fusions) that sum in another order, and
whose ``lax.cond`` over padding frames becomes a select; the float differences grow, through
tracking, into other boxes. :func:`write_sweep` writes the table (Markdown and JSON) and a plot
of AUC per setting (decision record: "Sweeps: the unbatched step in threads").
"""
from __future__ import annotations

import concurrent.futures
import itertools
import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from jvtrack import evaluation, evaluation_report
from jvtrack import sequences as sequences_io
from jvtrack.api import Method, thread_count, track, tracker_options


class SweepResult(NamedTuple):
    """AUC, precision and boxes of every setting on every sequence."""

    method: str  # the tracker's name (Tracker.name)
    names: tuple[str, ...]  # (B,) sequence names
    settings: tuple[dict, ...]  # (P,) {parameter name: value} of each setting
    auc: np.ndarray  # (P, B) float64 OPE AUC
    precision20: np.ndarray  # (P, B) float64 precision at 20 px
    # [p][b]: (T_b, 4) float32 boxes of setting p on sequence b, exactly jvtrack.track's
    boxes: tuple[tuple[np.ndarray, ...], ...]

    @property
    def mean_auc(self) -> np.ndarray:
        """(P,) mean AUC over the sequences."""
        return self.auc.mean(axis=1)


def param_grid(params: Any, grid: dict[str, Sequence[float]]) -> tuple[tuple[Any, ...],
                                                                       tuple[dict, ...]]:
    """Every combination of ``grid``'s values on top of ``params``.

    Args:
      params: a params NamedTuple of () float arrays (e.g. the tracker's defaults).
      grid: {field name: values}; the last name varies fastest.
    Returns:
      ``(each, settings)``: the (P,) tuple of params NamedTuples, ``P = prod(len(values))``,
      each ``params`` with the setting's fields replaced (each value in its field's dtype),
      and the (P,) tuple of {name: value} dicts.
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
    each = tuple(params._replace(**{
        name: jnp.asarray(value, jnp.asarray(getattr(params, name)).dtype)
        for name, value in setting.items()}) for setting in settings)
    return each, settings


def sweep(seqs: Iterable[sequences_io.Sequence | tuple[str, np.ndarray, np.ndarray]],
          grid: dict[str, Sequence[float]], *, method: Method = "color", config: Any = None,
          params: Any = None, weights: Any = None, workers: int | None = None,
          cluster: Any = None, folder=None) -> SweepResult:
    """AUC of every combination of parameter values on every sequence.

    Each (setting, sequence) run is :func:`jvtrack.track` on the sequence's frames from its
    first ground-truth box, with the setting's params: the boxes ``track`` gives, scored by
    :func:`jvtrack.evaluation.sequence_metrics` against the ground truth (as ``jvtrack eval``).

    Args:
      seqs: :class:`jvtrack.sequences.Sequence` objects, or ``(name, frames, boxes)`` tuples
        with frames (T, H, W, 3) uint8 RGB and boxes (T, 4) float ground truth (row 0 = the
        first box; NaN rows are not evaluated).
      grid: {params field: values} (see :func:`param_grid`); ``{}`` runs the defaults once.
      method: a name from :data:`jvtrack.trackers.METHODS` or a
        :class:`~jvtrack.trackers.driver.Tracker`, as for :func:`jvtrack.track`.
      config: static tracker configuration (default: the tracker's default).
      params: params the grid starts from (default: the tracker's defaults).
      weights: the tracker's weights (default: its ``load_weights()``, or None), loaded once
        and shared by every run, not swept.
      workers: runs at once in threads (default: the usable cores + 1), longest sequence first.
      cluster: a :class:`jvtrack.distributed.Cluster`: the runs are tracked there instead, with
        the same calls (so the same boxes), each task's boxes written to ``folder`` (a resumed
        sweep tracks only the tasks not there).
    Returns:
      :class:`SweepResult`.
    """
    tracker, options = tracker_options(method, config, params, weights)
    each, settings = param_grid(options["params"], grid)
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
        if (frames.ndim != 4 or frames.shape[-1] != 3 or boxes.shape != (frames.shape[0], 4)
                or frames.shape[0] < 2):
            raise ValueError(f"sweep: sequence {name!r}: frames {frames.shape} and boxes "
                             f"{boxes.shape} do not match (need (T, H, W, 3) and (T, 4), T >= 2)")
    workers = thread_count(workers=workers)
    runs = sorted(itertools.product(range(len(settings)), range(len(items))),
                  key=lambda run: -items[run[1]][1].size)

    def tracked(run):
        p, b = run
        _, frames, gt = items[b]
        return track(frames, gt[0], method=tracker, config=options["config"], params=each[p],
                     weights=options["weights"])

    if cluster is None:
        with concurrent.futures.ThreadPoolExecutor(min(workers, len(runs))) as pool:
            done = dict(zip(runs, pool.map(tracked, runs)))
    else:
        done = _cluster_runs(cluster, folder, items, tracker, options, each, settings)
    auc = np.zeros((len(settings), len(items)))
    prec = np.zeros_like(auc)
    for (p, b), boxes in done.items():
        metrics = evaluation.sequence_metrics(boxes, items[b][2])
        auc[p, b], prec[p, b] = float(metrics.auc), float(metrics.precision20)
    boxes = tuple(tuple(done[p, b] for b in range(len(items))) for p in range(len(settings)))
    return SweepResult(tracker.name, tuple(n for n, _, _ in items), settings, auc, prec, boxes)


def _cluster_runs(cluster, folder, items, tracker, options, each, settings) -> dict:
    """``{(p, b): boxes}`` of every (setting, sequence) run, tracked on ``cluster`` as
    :func:`sweep` tracks them in threads (:func:`jvtrack.track` on the array)."""
    from jvtrack import distributed

    seqs = [sequences_io.Sequence(name, (), None, gt, frames=frames)
            for name, frames, gt in items]
    setups = [dict(method=tracker, config=options["config"], params=p,
                   weights=options["weights"]) for p in each]
    config = distributed.label(options["config"])
    keys = {(p, b): f"{name}/{tracker.name}/{config}/"
                    + ",".join(f"{k}={v!r}" for k, v in settings[p].items())
            for p in range(len(settings)) for b, (name, _, _) in enumerate(items)}
    runs = [distributed.Run(key, b, p, 0, tuple(items[b][2][0])) for (p, b), key in keys.items()]
    tracked = cluster.run(seqs, setups, runs, folder=folder,
                          desc=f"sweep {tracker.name}").tracked
    return {run: tracked[key].boxes for run, key in keys.items()}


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
    "write_sweep",
]
