"""Tracking results written as the benchmark toolkits read them (``jvtrack eval --format``).

Each format writes, for a tracker named ``tracker`` (``jvtrack-<method>``) under a folder
``out``:

- ``otb`` (got10k's ``ExperimentOTB``, ``ExperimentUAV123``, ... and the OTB toolkit's text
  results): ``out/<tracker>/<seq>.txt``, one ``x,y,w,h`` row per frame, and
  ``out/<tracker>/times/<seq>_time.txt``, one time in seconds per frame.
- ``got10k`` (``ExperimentGOT10k``, ``ExperimentLaSOT``'s GOT-10k-style records):
  ``out/<tracker>/<seq>/<seq>_001.txt`` and ``out/<tracker>/<seq>/<seq>_time.txt``.
- ``vot`` (the VOT toolkit's text trajectories, baseline experiment, repetition 1):
  ``out/<tracker>/baseline/<seq>/<seq>_001.txt``: ``1`` on the initialization frame, then one
  ``x,y,w,h`` rectangle per frame, 0-based as VOT's regions; and
  ``out/<tracker>/baseline/<seq>/<seq>_001_time.value``, one time in seconds per frame (the
  toolkit's per-frame property file).
- ``pysot`` (pysot-toolkit's OPE evaluation): ``out/<tracker>/<seq>.txt`` as ``otb``, and the
  dataset description pysot-toolkit loads, ``out/OTB_jvtrack.json``: ``{seq: {"video_dir",
  "init_rect", "img_names", "gt_rect", "attr"}}`` with absolute paths (pysot joins them to its
  ``--dataset_dir``, which leaves an absolute path as it is); evaluate with ``--dataset
  OTB_jvtrack --dataset_dir out --tracker_result_dir out``.

Boxes are written with 4 decimals, comma separated, without a header line; ``otb``, ``got10k``
and ``pysot`` boxes (and the JSON's ground truth) in the convention the caller chooses (1-based
as OTB's files by default), ``vot`` always 0-based. jvtrack tracks a sequence in one compiled
scan, so per-frame times are the sequence's tracking-only time spread evenly over its frames
after the first (every row ``1 / fps``, so a toolkit's mean of ``1 / time`` is jvtrack's FPS).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import numpy as np

FORMATS = ("otb", "got10k", "vot", "pysot")
PYSOT_DATASET = "OTB_jvtrack"  # pysot-toolkit picks its OTB reader for a name holding "OTB"


class Result(NamedTuple):
    """One sequence's result, as the writers take it."""

    name: str  # sequence name
    boxes: np.ndarray  # (T, 4) float [x, y, w, h], 0-based px
    gt: np.ndarray  # (T, 4) float ground truth, 0-based px (NaN rows: not annotated)
    seconds_per_frame: float  # tracking-only time per frame, s
    frame_paths: tuple[str, ...] = ()  # (T,) image files (pysot's JSON), () if none


def result_paths(fmt: str, tracker: str, seq_name: str) -> tuple[str, ...]:
    """The files ``fmt`` writes for one sequence, relative to ``out``."""
    if fmt in ("otb", "pysot"):
        paths = (f"{tracker}/{seq_name}.txt",)
        return paths + ((f"{tracker}/times/{seq_name}_time.txt",) if fmt == "otb" else ())
    if fmt == "got10k":
        return (f"{tracker}/{seq_name}/{seq_name}_001.txt",
                f"{tracker}/{seq_name}/{seq_name}_time.txt")
    if fmt == "vot":
        return (f"{tracker}/baseline/{seq_name}/{seq_name}_001.txt",
                f"{tracker}/baseline/{seq_name}/{seq_name}_001_time.value")
    raise ValueError(f"unknown result format {fmt!r}; expected one of {', '.join(FORMATS)}")


def shared_paths(fmt: str) -> tuple[str, ...]:
    """The files ``fmt`` writes once for all sequences, relative to ``out``."""
    return (f"{PYSOT_DATASET}.json",) if fmt == "pysot" else ()


def write_results(out, fmt: str, tracker: str, results: list[Result], *,
                  one_based: bool = True) -> list[Path]:
    """Write ``results`` in ``fmt`` under ``out`` (module docstring); returns the files written.

    Args:
      out: the output folder (subfolders are created).
      fmt: one of :data:`FORMATS`.
      tracker: the tracker's name in the layout (a folder name).
      results: one :class:`Result` per sequence.
      one_based: ``otb``, ``got10k`` and ``pysot`` boxes 1-based (OTB) or 0-based.
    """
    out = Path(out)
    shift = np.array([1.0, 1.0, 0.0, 0.0]) if one_based and fmt != "vot" else np.zeros(4)
    written = []
    for result in results:
        paths = [out / p for p in result_paths(fmt, tracker, result.name)]
        boxes = np.asarray(result.boxes, np.float64) + shift
        times = np.full(len(boxes), result.seconds_per_frame)
        rows = [_row(b) for b in boxes]
        if fmt == "vot":
            rows[0] = "1"  # VOT's code of the initialization frame
        _write_lines(paths[0], rows)
        if len(paths) > 1:
            _write_lines(paths[1], [f"{t:.9e}" for t in times])
        written += paths
    if fmt == "pysot":
        path = out / f"{PYSOT_DATASET}.json"
        path.write_text(json.dumps({r.name: _pysot_entry(r, shift) for r in results}, indent=1))
        written.append(path)
    return written


def _row(box) -> str:
    return ",".join(f"{v:.4f}" for v in box)


def _write_lines(path: Path, lines: list[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(line + "\n" for line in lines))


def _pysot_entry(result: Result, shift: np.ndarray) -> dict:
    gt = np.asarray(result.gt, np.float64) + shift
    paths = [str(Path(p).resolve()) for p in result.frame_paths]
    return {"video_dir": str(Path(paths[0]).parent) if paths else "",
            "init_rect": [round(float(v), 4) for v in gt[0]],
            "img_names": paths,
            "gt_rect": [[round(float(v), 4) for v in row] if np.isfinite(row).all() else
                        [0.0, 0.0, 0.0, 0.0] for row in gt],
            "attr": []}


__all__ = ["FORMATS", "PYSOT_DATASET", "Result", "result_paths", "shared_paths",
           "write_results"]
