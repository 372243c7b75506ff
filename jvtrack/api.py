"""The high-level Python API: :func:`track` one sequence, :func:`track_many` several at once.

Every function takes the tracking ``method`` as a name from :data:`jvtrack.trackers.METHODS`
(``"color"``, ``"vote"``, ``"concept"``) or as a :class:`~jvtrack.trackers.driver.Tracker`
object: one of the package's (``jvtrack.trackers.vote.TRACKER``) or a user's own init/step pair
(:mod:`jvtrack.trackers.driver` states the protocol).
"""
from __future__ import annotations

import concurrent.futures
import itertools
import os
import time
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from numpy.typing import ArrayLike

from jvtrack import sequences
from jvtrack.trackers import driver, get_tracker
from jvtrack.trackers.trackability import TrackabilityCheck, describe

Method = str | driver.Tracker  # a name from jvtrack.trackers.METHODS, or a Tracker object

CHUNK = 64  # frames per compiled chunk when tracking a stream of frames (at most)
CHUNK_BYTES = 32 * 2**20  # and at most this many bytes of frames per chunk (one frame at least)


def check_box(box: ArrayLike, image_hw: tuple[int, int], *, what: str = "box") -> np.ndarray:
    """A first-frame box as (4,) float32 ``[x, y, w, h]``; :class:`~jvtrack.sequences.SequenceError`
    (a ValueError) naming ``what`` unless it is 4 finite numbers of positive size overlapping an
    image of ``image_hw = (height, width)``."""
    b = sequences.parse_box(box, name=what)
    sequences.check_first_box(b, image_hw, what)
    return b.astype(np.float32)


def check_frames(frames: np.ndarray, *, what: str = "frames") -> np.ndarray:
    """``frames`` unchanged if (T >= 1, H, W, 3) uint8 RGB; else a ValueError naming ``what``."""
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"{what} must be (T, H, W, 3) RGB, got shape {frames.shape}")
    if frames.dtype != np.uint8:
        raise ValueError(f"{what} must be uint8 RGB, got dtype {frames.dtype}")
    if frames.shape[0] < 1:
        raise ValueError(f"{what} holds no frames")
    return frames


def tracker_options(method: Method, config: Any, params: Any,
                    weights: Any) -> tuple[driver.Tracker, dict[str, Any]]:
    """The :class:`~jvtrack.trackers.driver.Tracker` of ``method`` (a name or a Tracker) and its
    options ``{config, params, weights}``, each defaulted when None."""
    tracker = get_tracker(method)
    config = tracker.default_config if config is None else config
    params = tracker.default_params() if params is None else params
    if weights is None and tracker.load_weights is not None:
        weights = tracker.load_weights()
    return tracker, dict(config=config, params=params, weights=weights)


def track(frames: np.ndarray | Iterable[np.ndarray], box: ArrayLike, *, method: Method = "color",
          config: Any = None, params: Any = None, weights: Any = None) -> np.ndarray:
    """Track a target through a sequence.

    Args:
      frames: (T, H, W, 3) uint8 RGB array, or an iterable of (H, W, 3) uint8 RGB frames (tracked
        as a stream in chunks of at most :data:`CHUNK` frames and :data:`CHUNK_BYTES`, so
        decoding can overlap tracking). An array with 64-byte aligned data (as
        :func:`jvtrack.sequences.load_frames` returns, or :func:`jvtrack.sequences.empty_frames`
        makes) is read in place, and so is any other C-contiguous array (in chunks, each a byte
        view from a 64-byte boundary, :func:`jvtrack.trackers.driver.track_chunk_bytes`); one
        that is not contiguous is copied into aligned chunks as a stream is, each while the one
        before it is tracked, or at once when it holds at most :data:`CHUNK` frames (the same
        boxes every way; ``benchmarks/frames_in_place.py`` measures them).
      box: the target in the first frame, ``[x, y, w, h]`` 0-based px.
      method: a name from :data:`jvtrack.trackers.METHODS`, or a
        :class:`~jvtrack.trackers.driver.Tracker` (e.g. ``jvtrack.trackers.vote.TRACKER``, or
        a user's own init/step pair).
      config: the tracker's static configuration (default: its default preset).
      params: the tracker's numeric parameters pytree (default: its defaults).
      weights: the tracker's network weights pytree (default: its ``load_weights()``; None for
        trackers without weights).
    Returns:
      (T, 4) float32 numpy boxes; the first row is ``box``. A second call with the same shapes
      reuses the compiled function. :func:`track_outputs` returns the other per-frame outputs too.
    """
    return track_outputs(frames, box, method=method, config=config, params=params,
                         weights=weights).box


def track_outputs(frames: np.ndarray | Iterable[np.ndarray], box: ArrayLike, *,
                  method: Method = "color", config: Any = None, params: Any = None,
                  weights: Any = None) -> tuple[np.ndarray, ...]:
    """:func:`track`, returning every per-frame output of the tracker, not only the boxes.

    Args: as :func:`track`.
    Returns:
      the tracker's output NamedTuple (e.g. :class:`jvtrack.trackers.color.ColorOutput`) of
      numpy arrays with a leading axis of T frames: ``box`` (T, 4) float32 (exactly
      :func:`track`'s boxes), ``score`` (T,) float32 (the performance measure, Lambda),
      ``lost`` (T,) bool, ``status`` (T,) int32 (``jvtrack.trackers.driver.TRACKED``,
      ``PARTIAL`` or ``LOST``), and the tracker's other fields. Row 0 is the initialization:
      the given box, score 1 (the model compared with itself), not lost, status TRACKED, every
      other field 0 (:func:`jvtrack.trackers.driver.initial_output`). One compiled call, as
      :func:`track`.
    """
    tracker, options = tracker_options(method, config, params, weights)
    if not isinstance(frames, np.ndarray):
        return _track_stream(iter(frames), box, tracker, options)
    frames = check_frames(frames)
    box = check_box(box, frames.shape[1:3])
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    if frames.shape[0] == 1:
        return _first_row(tracker, frames[0], box, hw, options)
    if not in_place(frames):
        if frames.flags.c_contiguous:
            return _track_unaligned(frames, box, hw, tracker, options)
        if len(frames) > CHUNK:  # copied into aligned chunks, each while the last is tracked
            return _track_stream(iter(frames), box, tracker, options)
        aligned = sequences.empty_frames(frames.shape)  # short: one copy
        aligned[...] = frames
        frames = aligned
    # read in place (sequences.empty_frames); the call blocks until done with it
    frames = jax.device_put(frames, may_alias=True)
    outs = driver.track_sequence(tracker, frames, box, jnp.int32(frames.shape[0]), hw, **options)
    return _with_first_row(box, outs)


def in_place(frames: np.ndarray) -> bool:
    """Whether ``jax.device_put`` on the CPU reads ``frames`` in place: C-contiguous data
    starting on a 64-byte boundary (:func:`jvtrack.sequences.empty_frames`)."""
    return frames.flags.c_contiguous and frames.ctypes.data % 64 == 0


def _first_row(tracker, frame, box, image_hw, options):
    """Outputs of a one-frame sequence: frame 0's row only (leading axis 1)."""
    state = jax.eval_shape(lambda: tracker.init(frame, box, image_hw, **options))
    _, out = jax.eval_shape(lambda s: tracker.step(s, frame, image_hw, **options), state)
    return jax.tree.map(lambda x: np.asarray(x)[None], driver.initial_output(out, box))


def _with_first_row(box, outs):
    """Numpy outputs over frames 0..T-1 from the driver's outputs over frames 1..T-1."""
    first = driver.initial_output(jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape[1:], x.dtype),
                                               outs), box)
    return jax.tree.map(lambda f, o: np.concatenate([np.asarray(f)[None], np.asarray(o)]), first,
                        outs)


def trackability(frame: np.ndarray, box: ArrayLike, *, method: Method = "color",
                 config: Any = None, params: Any = None, weights: Any = None) -> TrackabilityCheck:
    """The track-ability check of ``method`` on a first frame (eqs. 4.3, 4.4; 5.2.1), compiled
    once per method, config and frame shape (:func:`jvtrack.trackers.driver.check_trackability`).

    Args:
      frame: (H, W, 3) uint8 RGB; box: ``[x, y, w, h]`` 0-based px.
      method, config, params, weights: as for :func:`track`.
    Returns:
      :class:`~jvtrack.trackers.trackability.TrackabilityCheck`: ``score`` (float, the
      tracker's ``(S_t - S_b) / S_x``) and ``verdict`` (str: ``"tracked"`` above 0.5, ``"may be
      tracked"`` above 0.2, else ``"cannot be tracked"``); ``str()`` of it reads
      ``"0.532 (tracked)"``.
    Raises:
      ValueError: a tracker without a ``trackability`` function, or a bad frame or box.
    """
    tracker, options = tracker_options(method, config, params, weights)
    frame = check_frames(np.asarray(frame)[None], what="frame")[0]
    box = check_box(box, frame.shape[:2])
    hw = jnp.asarray(frame.shape[:2], jnp.int32)
    if tracker.trackability is None:
        raise ValueError(f"tracker {tracker.name!r} has no trackability check")
    return describe(driver.check_trackability(tracker, frame, box, hw, **options))


def _chunk_length(frame_bytes: int) -> int:
    """Frames per chunk: at most :data:`CHUNK` and :data:`CHUNK_BYTES`, one at least."""
    return max(1, min(CHUNK, CHUNK_BYTES // frame_bytes))


def _chunk_buffer(chunk: int, frame_shape) -> tuple[np.ndarray, np.ndarray]:
    """An aligned (chunk * F + 64,) byte buffer for :func:`driver.track_chunk_bytes` (frames at
    offset 0) and its first chunk * F bytes as (chunk, *frame_shape) frames."""
    size = int(np.prod(frame_shape))
    data = sequences.empty_frames((chunk * size + 64,))
    return data, data[:chunk * size].reshape(chunk, *frame_shape)


def _track_chunks(first, box, image_hw, tracker, options, chunks):
    """Outputs over frames 0..T-1 of :func:`driver.track_chunk_bytes` after frame 0 ``first``
    with ``box``: ``chunks(done)`` yields ``(data, offset, n)`` (``n`` real frames), each drawn
    after the one before is dispatched and its ``(outs, n)`` appended to ``done``."""
    carry = driver.init_state(tracker, first, box, image_hw, **options)
    done = []
    for data, offset, n in chunks(done):
        carry, outs = driver.track_chunk_bytes(
            tracker, carry, jax.device_put(data, may_alias=True), jnp.int32(offset),
            jnp.int32(n), image_hw, frame_shape=first.shape, **options)
        done.append((outs, n))
    if not done:
        return _first_row(tracker, first, box, image_hw, options)
    outs = jax.tree.map(lambda *xs: np.concatenate([np.asarray(x)[:n] for x, (_, n) in
                                                    zip(xs, done)]), *[o for o, _ in done])
    return _with_first_row(box, outs)


def _track_unaligned(frames: np.ndarray, box, image_hw, tracker, options):
    """Outputs of a C-contiguous array whose data is off a 64-byte boundary, read in place:
    each chunk is a byte view of the array from the 64-byte boundary at or before its first
    frame (:func:`driver.track_chunk_bytes`); only a last chunk whose view would run past the
    array's end is copied."""
    chunk = _chunk_length(frames[0].nbytes)
    size = frames[0].nbytes
    data = frames.reshape(-1)

    def chunks(_):
        for first in range(1, len(frames), chunk):
            n = min(chunk, len(frames) - first)
            start = first * size - (data.ctypes.data + first * size) % 64
            if 0 <= start and start + chunk * size + 64 <= data.size:
                yield data[start:start + chunk * size + 64], first * size - start, n
            else:
                spare, spare_frames = _chunk_buffer(chunk, frames.shape[1:])
                spare[n * size:] = 0
                spare_frames[:n] = frames[first:]
                yield spare, 0, n

    return _track_chunks(frames[0], box, image_hw, tracker, options, chunks)


def _track_stream(frames: Iterable, box, tracker, options):
    first = next(frames, None)
    if first is None:
        raise ValueError("frames holds no frames")
    first = check_frames(np.asarray(first)[None], what="frame 0")[0]
    chunk = _chunk_length(first.nbytes)
    box = check_box(box, first.shape[:2])
    hw = jnp.asarray(first.shape[:2], jnp.int32)
    # Two buffers take turns: the dispatch is asynchronous, so one chunk is filled while the
    # other is tracked; a buffer is refilled once the chunk read from it is done (a fresh buffer
    # for every chunk would cost a page fault per 4 KiB written).
    buffers = [_chunk_buffer(chunk, first.shape) for _ in range(2)]

    def chunks(done):
        for turn in itertools.count():
            data, buffer = buffers[turn % 2]
            if turn >= 2:
                jax.block_until_ready(done[turn - 2][0])
            n = 0
            for frame in frames:
                if frame.shape != first.shape or frame.dtype != np.uint8:
                    raise ValueError(f"frame {1 + chunk * turn + n} is {frame.dtype} "
                                     f"{frame.shape}; expected uint8 {first.shape} like frame 0")
                buffer[n] = frame
                n += 1
                if n == chunk:
                    break
            if n:
                buffer[n:] = 0
                # used in place, so not written again before this chunk is tracked
                yield data, 0, n
            if n < chunk:
                return

    return _track_chunks(first, box, hw, tracker, options, chunks)


def thread_count(*, workers: int | None = None) -> int:
    """``workers`` threads, checked to be >= 1, or by default the usable cores + 1: one thread
    more than cores keeps every core busy while a thread is in Python between compiled calls
    (decision record: "track_many and sweep: threads = usable cores + 1")."""
    if workers is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
        return (cores or 1) + 1
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    return workers


def track_many(frames_list: Sequence[np.ndarray], boxes: ArrayLike, *, method: Method = "color",
               config: Any = None, params: Any = None, weights: Any = None,
               workers: int | None = None) -> list[np.ndarray]:
    """Track several sequences at once, for throughput.

    Each sequence is tracked by :func:`track` in one of ``workers`` threads, longest first: jax
    releases the GIL while a compiled call runs, so the sequences run on all cores side by side.
    Each sequence gets exactly the boxes of :func:`track` on it alone, and compiles as it would
    (once per new frame shape). Every sequence and box is checked before any is tracked.

    Args:
      frames_list: B arrays (T_i, H_i, W_i, 3) uint8 RGB.
      boxes: (B, 4) first-frame boxes ``[x, y, w, h]``.
      method, config, params, weights: as for :func:`track` (shared by all sequences).
      workers: threads (default: the usable cores + 1).
    Returns:
      B numpy arrays (T_i, 4) float32, each starting with its given box.
    """
    if len(frames_list) == 0:
        raise ValueError("track_many needs at least one sequence")
    if len(boxes) != len(frames_list):
        raise ValueError(f"{len(frames_list)} sequences but {len(boxes)} boxes")
    workers = thread_count(workers=workers)
    for i, f in enumerate(frames_list):
        check_frames(f, what=f"sequence {i} frames")
    first = [check_box(b, f.shape[1:3], what=f"box of sequence {i}")
             for i, (b, f) in enumerate(zip(boxes, frames_list))]
    tracker, options = tracker_options(method, config, params, weights)
    longest_first = sorted(range(len(frames_list)), key=lambda i: -len(frames_list[i]))
    with concurrent.futures.ThreadPoolExecutor(min(workers, len(frames_list))) as pool:
        futures = {i: pool.submit(track, frames_list[i], first[i], method=tracker, **options)
                   for i in longest_first}
        return [futures[i].result() for i in range(len(frames_list))]


class Timed(NamedTuple):
    """Boxes from :func:`track_timed` with the compile and tracking-only wall times."""

    boxes: np.ndarray     # (T, 4) float32 [x, y, w, h]
    compile_s: float      # first call minus the timed calls' median, seconds
    track_s: float        # median of the timed calls (frames in memory, compiled), seconds

    @property
    def fps(self) -> float:
        """Tracking-only frames per second (frames after the first)."""
        return (len(self.boxes) - 1) / max(self.track_s, 1e-9)


def track_timed(frames: np.ndarray, box: ArrayLike, *, method: Method = "color", config: Any = None,
                params: Any = None, weights: Any = None, repeats: int = 1) -> Timed:
    """:func:`track` on in-memory frames, once to compile (when the shape is new), then
    ``repeats`` times timed as tracking only (the median is reported). All calls give the same
    boxes."""
    if repeats < 1:
        raise ValueError(f"track_timed: repeats must be >= 1, got {repeats}")
    tracker, options = tracker_options(method, config, params, weights)
    start = time.perf_counter()
    track(frames, box, method=tracker, **options)
    first = time.perf_counter() - start
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        boxes = track(frames, box, method=tracker, **options)
        seconds.append(time.perf_counter() - start)
    median = float(np.median(seconds))
    return Timed(boxes, max(first - median, 0.0), median)
