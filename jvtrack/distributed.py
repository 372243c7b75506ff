"""Tracking runs on a Ray cluster: the ``--ray [ADDRESS]`` of ``jvtrack eval``, ``jvtrack
sweep`` and ``benchmarks/robustness.py``.

A :class:`Run` is one (sequence, setting, protocol run): the tracker of one setting on one
sequence's frames from a start frame and a first box. :meth:`Cluster.run` groups the runs into
tasks of at least ``min_frames`` frames (a task does at least about a second of work: Ray's
advice is that tiny tasks gain nothing), hands them to Ray actors (:class:`_Worker`, one CPU
each; Ray spawns their processes, nothing is forked after jax has started), and streams the
results back in bounded ``ray.wait`` batches behind the project's progress bar. Each finished
task is written to the results folder (``<sha1 of its runs>.npz``) before the next result is
taken, so a run that is stopped resumes where it stopped and a rerun of a finished one tracks
nothing.

Each actor runs exactly the call a local run makes (:func:`jvtrack.track` on an array or as a
stream, or :func:`jvtrack.api.track_timed`), so its boxes are a local run's, to the digit. An
actor's XLA runs on one thread (``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false``,
``OMP_NUM_THREADS=1`` in its ``runtime_env``), so N actors on N cores do not oversubscribe; its
compiled functions stay warm across tasks, and it uses the persistent compilation cache
(:func:`jvtrack.calibration.compilation_cache.enable_compilation_cache`), one folder per
machine, shared by the actors there. ``ray`` is imported only by :func:`connect` (decision
record "Ray for whole benchmarks").
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import socket
import tempfile
import time
import warnings
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

INSTALL = 'pip install "jvtrack[ray]"'
MIN_TASK_FRAMES = 600  # frames a task tracks at least (several hundred frames per second)
CONNECT_TIMEOUT = 5.0  # seconds an ADDRESS has to accept a connection
IN_FLIGHT = 2  # tasks queued per actor: one running, one waiting
MODES = ("array", "stream", "timed")
RESULTS_FOLDER = "ray-tasks"  # where eval and sweep write the tasks' results under --out


class Run(NamedTuple):
    """One (sequence, setting, protocol run)."""

    key: str  # unique and stable name, e.g. "Girl/color/TRE/3" (the results files hold it)
    sequence: int  # index into the sequences given to Cluster.run
    setting: int  # index into the settings given to Cluster.run
    start: int  # first frame tracked, 0-based
    box: tuple[float, float, float, float]  # first box [x, y, w, h], 0-based px
    # "array": jvtrack.track(frames[start:]); "stream": the same on iter(frames[start:]), as
    # jvtrack.robustness.track_runs; "timed": jvtrack.api.track_timed(frames[start:]), as eval
    mode: str = "array"


class Tracked(NamedTuple):
    """The result of one :class:`Run`."""

    boxes: np.ndarray  # (T - start, 4) float boxes, row 0 the run's box
    seconds: float  # wall time of the tracking call ("timed": tracking only, compiled)


class Outcome(NamedTuple):
    """The results of :meth:`Cluster.run` and how many tasks were tracked."""

    tracked: dict[str, Tracked]  # {Run.key: Tracked}
    tasks: int  # tasks in all
    ran: int  # tasks tracked by this call (the others were read from the results folder)


class RayUnavailable(ValueError):
    """``--ray`` where ray is not installed, or an ADDRESS where no cluster answers."""


def connect(*, address: str | None = None, workers: int | None = None,
            python_path: Sequence[str] = ()) -> Cluster:
    """Connect to Ray: a local one started for this run (``address`` None or ``""``) or the
    running cluster at ``address`` (``"auto"``, ``"HOST:PORT"``, ``"ray://HOST:10001"``).

    Args:
      workers: actors (one CPU each); default: a local Ray's usable cores, a cluster's CPUs.
      python_path: folders the actors import from besides the installed packages (e.g.
        ``benchmarks/`` for its OpenCV runs).
    Raises:
      RayUnavailable: ray is not installed (naming :data:`INSTALL`), or no cluster answers at
        ``address``.
    """
    try:
        import ray
    except ImportError:
        raise RayUnavailable(f"--ray needs the ray package: {INSTALL}") from None
    if workers is not None and workers < 1:
        raise ValueError(f"--ray-workers must be >= 1, got {workers}")
    env = {"XLA_FLAGS": " ".join(filter(None, (os.environ.get("XLA_FLAGS"),
                                                 "--xla_cpu_multi_thread_eigen=false"))),
           "OMP_NUM_THREADS": "1"}
    for name in ("JAX_PLATFORMS", "JVTRACK_CACHE_DIR"):
        if os.environ.get(name):
            env[name] = os.environ[name]
    paths = [str(Path(p).resolve()) for p in python_path]
    if paths:
        env["PYTHONPATH"] = os.pathsep.join(paths + [os.environ.get("PYTHONPATH", "")]).rstrip(
            os.pathsep)
    options = dict(runtime_env={"env_vars": env}, include_dashboard=False, log_to_driver=False,
                   configure_logging=False)
    if ray.is_initialized():
        raise RayUnavailable("--ray: this process is already connected to Ray")
    if address:
        _check_reachable(address)
        try:
            ray.init(address=address, **options)
        except Exception as err:  # ConnectionError, or ValueError for a malformed address
            reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise RayUnavailable(f"--ray {address}: no Ray cluster answers there ({reason})"
                                 ) from None
        temp_dir = None
    else:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
        temp_dir = tempfile.mkdtemp(prefix="jvtrack-ray-")  # its logs, removed by close()
        with warnings.catch_warnings():  # Ray starts its processes with fork + exec
            warnings.filterwarnings("ignore", message="os.fork", category=RuntimeWarning)
            ray.init(num_cpus=workers or cores or os.cpu_count() or 1, _temp_dir=temp_dir,
                     **options)
    return Cluster(workers or max(1, int(ray.cluster_resources().get("CPU", 1))),
                   temp_dir=temp_dir)


def _check_reachable(address: str, *, timeout: float = CONNECT_TIMEOUT) -> None:
    """RayUnavailable where nothing accepts a TCP connection at a ``HOST:PORT`` or
    ``ray://HOST:PORT`` address within ``timeout`` seconds (``ray.init`` itself retries for
    minutes); ``auto`` is left to Ray."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep:
        if address == "auto":
            return
        raise RayUnavailable(f"--ray {address}: expected auto, HOST:PORT or ray://HOST:PORT")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except (OSError, ValueError) as err:
        raise RayUnavailable(f"--ray {address}: no Ray cluster answers there "
                             f"({getattr(err, 'strerror', None) or err})") from None


def tasks_of(runs: Sequence[Run], lengths: Sequence[int], *,
             min_frames: int = MIN_TASK_FRAMES) -> list[tuple[Run, ...]]:
    """The runs grouped into tasks of at least ``min_frames`` frames (the last may be shorter),
    in order of (sequence, setting, start), so that a task loads few sequences.

    Args:
      lengths: frames of each sequence (a run tracks ``lengths[run.sequence] - run.start``).
    """
    keys = [r.key for r in runs]
    if len(set(keys)) != len(keys):
        raise ValueError("runs: every run needs its own key")
    tasks, group, frames = [], [], 0
    for run in sorted(runs, key=lambda r: (r.sequence, r.setting, r.start, r.key)):
        group.append(run)
        frames += lengths[run.sequence] - run.start
        if frames >= min_frames:
            tasks.append(tuple(group))
            group, frames = [], 0
    if group:
        tasks.append(tuple(group))
    return tasks


def label(value: Any) -> str:
    """A short stable name of a setting for :attr:`Run.key`: the first 12 hex digits of the
    SHA-1 of ``repr(value)`` (a config or options that differ name other runs)."""
    return hashlib.sha1(repr(value).encode()).hexdigest()[:12]


def task_file(folder: Path, task: Sequence[Run]) -> Path:
    """The results file of ``task``: named by the SHA-1 of its runs' keys, starts, boxes and
    modes, so a changed run is another task."""
    text = "\n".join(f"{r.key}|{r.start}|{','.join(repr(float(v)) for v in r.box)}|{r.mode}"
                     for r in task)
    return folder / f"{hashlib.sha1(text.encode()).hexdigest()}.npz"


def _write(path: Path, task: Sequence[Run], tracked: Sequence[Tracked]) -> None:
    """One task's results, written to a temporary file and renamed (never half-written)."""
    arrays = {f"boxes{i}": t.boxes for i, t in enumerate(tracked)}
    part = path.with_name(f".{path.stem}.{os.getpid()}.part.npz")
    np.savez(part, keys=np.array([r.key for r in task]),
             seconds=np.array([t.seconds for t in tracked], np.float64), **arrays)
    os.replace(part, path)


def _read(path: Path, task: Sequence[Run]) -> dict[str, Tracked] | None:
    """A task's stored results, or None where the file is missing or not this task's."""
    if not path.is_file():
        return None
    try:
        with np.load(path) as data:
            if data["keys"].tolist() != [r.key for r in task]:
                return None
            return {r.key: Tracked(data[f"boxes{i}"], float(data["seconds"][i]))
                    for i, r in enumerate(task)}
    except (OSError, ValueError, KeyError):
        return None


class _Worker:
    """A Ray actor (one CPU): tracks the runs of a task, its compiled functions warm across
    tasks, the sequence it tracks last in memory."""

    def __init__(self):
        from jvtrack.calibration.compilation_cache import enable_compilation_cache

        enable_compilation_cache()
        self._inputs = {}  # {object ref hex: the sequences or the settings}
        self._frames = (None, None)  # ((ref hex, index), (T, H, W, 3) uint8)

    def _get(self, ref):
        import ray

        if ref.hex() not in self._inputs:
            self._inputs[ref.hex()] = ray.get(ref)
        return self._inputs[ref.hex()]

    def _load(self, sequences_ref, index):
        from jvtrack import sequences as sequences_io

        key = (sequences_ref.hex(), index)
        if self._frames[0] != key:
            self._frames = (None, None)  # free the last sequence before loading the next
            self._frames = (key, sequences_io.load_frames(self._get(sequences_ref)[index]))
        return self._frames[1]

    def run(self, sequences_ref, settings_ref, task):
        """``[Tracked]`` of each run of ``task``; ``*_ref``: one-element lists holding the
        object refs of the sequences and the settings (passed in a list, so not resolved for
        every task)."""
        from jvtrack import api

        sequences_ref, settings_ref = sequences_ref[0], settings_ref[0]
        keep = {sequences_ref.hex(), settings_ref.hex()}  # an earlier Cluster.run's are dropped
        self._inputs = {k: v for k, v in self._inputs.items() if k in keep}
        settings = self._get(settings_ref)
        out = []
        for run in task:
            frames = self._load(sequences_ref, run.sequence)[run.start:]
            setting, box = settings[run.setting], np.asarray(run.box, np.float64)
            start = time.perf_counter()
            if callable(setting):
                boxes = setting(frames, box)
            elif run.mode == "timed":
                timed = api.track_timed(frames, box, **setting)
                out.append(Tracked(np.asarray(timed.boxes), timed.track_s))
                continue
            else:
                boxes = api.track(iter(frames) if run.mode == "stream" else frames, box,
                                  **setting)
            out.append(Tracked(np.asarray(boxes), time.perf_counter() - start))
        return out


class Cluster:
    """A connection to Ray (from :func:`connect`) and its actors, made at the first
    :meth:`run` and kept warm for the next; a context manager that shuts Ray down at its end
    (:meth:`close`)."""

    def __init__(self, workers: int, *, temp_dir: str | None = None):
        self.workers = workers
        self._actors = []
        self._temp_dir = temp_dir  # a local Ray's session folder

    def run(self, sequences: Sequence, settings: Sequence[dict[str, Any] | Callable],
            runs: Sequence[Run], *, folder=None, desc: str = "tracking",
            min_frames: int = MIN_TASK_FRAMES) -> Outcome:
        """Track ``runs`` on the cluster.

        Args:
          sequences: :class:`jvtrack.sequences.Sequence` objects (frames in memory travel
            through Ray's object store; frame files are read by the actors, so a cluster's
            machines need them at the same absolute path).
          settings: per setting, the keyword arguments of :func:`jvtrack.track` (``method``,
            ``config``, ``params``, ``weights``), or a callable ``(frames, box) -> boxes`` for
            another tracker (frames (T, H, W, 3) uint8 RGB from the start frame; importable by
            the actors).
          runs: the :class:`Run` objects (``mode`` "array", "stream" or "timed").
          folder: the results folder (created): tasks whose file is there are read, not
            tracked, and each task tracked is written there as it finishes; None: none.
          desc: the progress bar's label.
        Returns:
          :class:`Outcome`.
        """
        import ray

        from jvtrack.cli import progress

        for run in runs:
            if run.mode not in MODES:
                raise ValueError(f"run {run.key}: mode {run.mode!r} is not one of {MODES}")
            if not (0 <= run.sequence < len(sequences) and 0 <= run.setting < len(settings)):
                raise ValueError(f"run {run.key}: no sequence {run.sequence} or setting "
                                 f"{run.setting}")
        seqs = [_absolute(s) for s in sequences]
        tasks = tasks_of(runs, [s.num_frames for s in seqs], min_frames=min_frames)
        folder = None if folder is None else Path(folder)
        tracked, todo = {}, []
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)
        for task in tasks:
            stored = None if folder is None else _read(task_file(folder, task), task)
            if stored is None:
                todo.append(task)
            else:
                tracked.update(stored)
        if todo:
            refs = [ray.put(seqs)], [ray.put(list(settings))]
            finished = self._finished(todo, *refs)
            for task, results in progress.bar(finished, total=len(todo), unit="task",
                                              desc=f"{desc} on Ray ({self.workers} worker"
                                                   f"{'s' if self.workers > 1 else ''})",
                                              first_compiles=True):
                if folder is not None:
                    _write(task_file(folder, task), task, results)
                tracked.update({r.key: t for r, t in zip(task, results)})
        return Outcome(tracked, len(tasks), len(todo))

    def _finished(self, todo, sequences_ref, settings_ref):
        """``(task, [Tracked])`` as the tasks finish, at most :data:`IN_FLIGHT` per actor
        submitted at once, collected with bounded ``ray.wait`` calls."""
        import ray

        if not self._actors:
            actor = ray.remote(num_cpus=1)(_Worker)
            self._actors = [actor.remote() for _ in range(self.workers)]
        queue, in_flight = deque(todo), {}
        load = dict.fromkeys(range(len(self._actors)), 0)
        try:
            while queue or in_flight:
                for a in load:
                    while queue and load[a] < IN_FLIGHT:
                        task = queue.popleft()
                        ref = self._actors[a].run.remote(sequences_ref, settings_ref, task)
                        in_flight[ref] = (a, task)
                        load[a] += 1
                ready, _ = ray.wait(list(in_flight), num_returns=1)
                for ref in ready:
                    a, task = in_flight.pop(ref)
                    load[a] -= 1
                    try:
                        results = ray.get(ref)
                    except ray.exceptions.RayTaskError as err:
                        raise err.as_instanceof_cause() from None
                    yield task, results
        finally:  # stopped (an error, Ctrl-C): the tasks still running are dropped
            for ref in in_flight:
                with contextlib.suppress(Exception):  # a task that has just finished
                    ray.cancel(ref)

    def close(self) -> None:
        """Shut the connection (and a local Ray) down."""
        import ray

        self._actors = []
        ray.shutdown()
        if self._temp_dir is not None:
            shutil.rmtree(self._temp_dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _absolute(seq):
    """``seq`` with its frame files and video as absolute paths (the actors' folder is not the
    caller's)."""
    return seq._replace(frame_paths=tuple(str(Path(p).absolute()) for p in seq.frame_paths),
                        video_path=None if seq.video_path is None
                        else str(Path(seq.video_path).absolute()))


__all__ = [
    "INSTALL",
    "MIN_TASK_FRAMES",
    "Cluster",
    "Outcome",
    "RayUnavailable",
    "Run",
    "Tracked",
    "connect",
    "label",
    "task_file",
    "tasks_of",
]
