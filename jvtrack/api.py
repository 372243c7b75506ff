"""The high-level Python API: :func:`track` one sequence, :func:`track_many` several at once."""
from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from typing import NamedTuple
import jax
import jax.numpy as jnp
import numpy as np

from jvtrack import sequences
from jvtrack.trackers import driver, get_tracker
from jvtrack.trackers.trackability import describe

CHUNK = 64  # frames per compiled chunk when tracking a stream of frames
LANES = 2  # sequences tracked at once by track_many: one per core of the 2-core target machine
LANE_CHUNK = 16  # frames per lane per track_many call (measured: less host copying than 64)


def check_box(box, image_hw, *, what: str = "box") -> np.ndarray:
    """A first-frame box as (4,) float32 ``[x, y, w, h]``; :class:`~jvtrack.sequences.SequenceError`
    (a ValueError) naming ``what`` unless it is 4 finite numbers of positive size overlapping an
    image of ``image_hw = (height, width)``."""
    b = sequences.parse_box(box, name=what)
    sequences.check_first_box(b, image_hw, what)
    return b.astype(np.float32)


def _check_frames(frames: np.ndarray, *, what: str = "frames") -> np.ndarray:
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"{what} must be (T, H, W, 3) RGB, got shape {frames.shape}")
    if frames.dtype != np.uint8:
        raise ValueError(f"{what} must be uint8 RGB, got dtype {frames.dtype}")
    if frames.shape[0] < 1:
        raise ValueError(f"{what} holds no frames")
    return frames


def _setup(method, config, params):
    tracker = get_tracker(method)
    cfg = tracker.default_cfg if config is None else config
    return tracker, cfg, tracker.default_params() if params is None else params


def track(frames, box, method: str = "color", config=None, params=None) -> np.ndarray:
    """Track a target through a sequence.

    Args:
      frames: (T, H, W, 3) uint8 RGB array, or an iterable of (H, W, 3) uint8 RGB frames (tracked
        as a stream in chunks of :data:`CHUNK` frames, so decoding can overlap tracking).
      box: the target in the first frame, ``[x, y, w, h]`` 0-based px.
      method: a name from :data:`jvtrack.trackers.METHODS`.
      config: the tracker's static configuration (default: its default preset).
      params: the tracker's numeric parameters pytree (default: its defaults).
    Returns:
      (T, 4) float32 numpy boxes; the first row is ``box``. A second call with the same shapes
      reuses the compiled function.
    """
    tracker, cfg, params = _setup(method, config, params)
    if not isinstance(frames, np.ndarray):
        return _track_stream(iter(frames), box, tracker, cfg, params)
    frames = _check_frames(frames)
    box = check_box(box, frames.shape[1:3])
    if frames.shape[0] == 1:
        return box[None]
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    outs = driver.track_sequence(tracker, frames, box, params, jnp.int32(frames.shape[0]), hw, cfg=cfg)
    return np.concatenate([box[None], np.asarray(outs.box)])


def trackability(frame, box, method: str = "color", config=None, params=None) -> str:
    """The track-ability check of ``method`` on a first frame (H, W, 3) uint8 RGB and box
    ``[x, y, w, h]``, in words: ``"0.532 (tracked)"`` (thresholds 0.5 and 0.2, eq. 4.4)."""
    tracker, cfg, params = _setup(method, config, params)
    frame = _check_frames(np.asarray(frame)[None], what="frame")[0]
    box = check_box(box, frame.shape[:2])
    hw = jnp.asarray(frame.shape[:2], jnp.int32)
    return describe(tracker.trackability(frame, box, hw, cfg, params))


def _track_stream(frames: Iterable, box, tracker, cfg, params, chunk: int = CHUNK) -> np.ndarray:
    first = next(frames, None)
    if first is None:
        raise ValueError("frames holds no frames")
    first = _check_frames(np.asarray(first)[None], what="frame 0")[0]
    box = check_box(box, first.shape[:2])
    hw = jnp.asarray(first.shape[:2], jnp.int32)
    carry = driver.init_state(tracker, first, box, params, hw, cfg=cfg)
    # Each chunk goes to a fresh buffer and its result stays on the device until the end: the
    # dispatch is asynchronous, so the next chunk is decoded while this one is tracked.
    chunks = []
    done = False
    while not done:
        buffer = np.zeros((chunk, *first.shape), np.uint8)
        n = 0
        for frame in frames:
            if frame.shape != first.shape or frame.dtype != np.uint8:
                raise ValueError(f"frame {1 + chunk * len(chunks) + n} is {frame.dtype} {frame.shape}; "
                                 f"expected uint8 {first.shape} like frame 0")
            buffer[n] = frame
            n += 1
            if n == chunk:
                break
        done = n < chunk
        if n:
            carry, outs = driver.track_chunk(tracker, carry, buffer, jnp.int32(n), params, hw, cfg=cfg)
            chunks.append((outs.box, n))
    boxes = [box[None]] + [np.asarray(b)[:n] for b, n in chunks]
    return np.concatenate(boxes).astype(np.float32)


def _assign_lanes(lengths: Sequence[int], lanes: int) -> list[list[int]]:
    """Sequence indices per lane: longest first, each to the lane with the fewest frames so far
    (so the lanes finish close together)."""
    queues: list[list[int]] = [[] for _ in range(lanes)]
    load = [0] * lanes
    for i in sorted(range(len(lengths)), key=lambda i: -lengths[i]):
        b = load.index(min(load))
        queues[b].append(i)
        load[b] += lengths[i]
    return queues


class _Schedule(NamedTuple):
    """Sequences packed end to end into lanes: sequence i holds slots [t_i, t_i + T_i) of its lane."""

    offsets: dict          # sequence index -> (lane, first slot t_i)
    lengths: list          # T_i per sequence
    slots: driver.LaneChunk  # every slot (S, lanes, ...) but ``frames`` (None: filled per chunk)


def _schedule(frames_list, first, lanes: int) -> _Schedule:
    lengths = [f.shape[0] for f in frames_list]
    queues = _assign_lanes(lengths, lanes)
    offsets = {}
    for b, queue in enumerate(queues):
        t = 0
        for i in queue:
            offsets[i] = (b, t)
            t += lengths[i]
    size = -(-max(sum(lengths[i] for i in q) for q in queues) // LANE_CHUNK) * LANE_CHUNK
    valid = np.zeros((size, lanes), bool)
    starts = np.zeros((size, lanes), bool)
    hws = np.ones((size, lanes, 2), np.int32)
    boxes = np.zeros((size, lanes, 4), np.float32)
    for i, (b, t) in offsets.items():
        valid[t:t + lengths[i], b] = True
        starts[t, b] = True
        hws[t:t + lengths[i], b] = frames_list[i].shape[1:3]
        boxes[t, b] = first[i]
    return _Schedule(offsets, lengths, driver.LaneChunk(None, boxes, hws, starts, valid))


def _aligned_frames(shape) -> np.ndarray:
    """An uninitialized uint8 array whose data is 64-byte aligned: jax on CPU then uses it in
    place (it copies other arrays, into fresh memory: measured 0.6 ms per 360 x 640 frame)."""
    raw = np.empty(int(np.prod(shape)) + 64, np.uint8)
    offset = (-raw.ctypes.data) % 64
    return raw[offset:offset + int(np.prod(shape))].reshape(shape)


def _fill_chunk(buffer, held, t0, frames_list, schedule: _Schedule) -> None:
    """Copy the frames of slots [t0, t0 + LANE_CHUNK) into ``buffer`` (LANE_CHUNK, lanes, H, W, 3),
    zeroing the padding of slots whose ``held`` (LANE_CHUNK, lanes, 2) image size changes."""
    for i, (b, t) in schedule.offsets.items():
        lo, hi = max(t0, t), min(t0 + LANE_CHUNK, t + schedule.lengths[i])
        if lo >= hi:
            continue
        h, w = frames_list[i].shape[1:3]
        dst = buffer[lo - t0:hi - t0, b]
        dst[:, :h, :w] = frames_list[i][lo - t:hi - t]
        stale = np.flatnonzero((held[lo - t0:hi - t0, b] != (h, w)).any(-1))
        dst[stale, h:] = 0
        dst[stale, :h, w:] = 0
        held[lo - t0:hi - t0, b] = (h, w)


def track_many(frames_list: Sequence[np.ndarray], boxes, method: str = "color", config=None,
               params=None, *, lanes: int = LANES) -> list[np.ndarray]:
    """Track several sequences at once, for throughput.

    The sequences are packed end to end into ``lanes`` queues (longest first, to the least loaded
    lane) that :func:`jvtrack.trackers.driver.track_lanes` advances side by side in chunks of
    :data:`LANE_CHUNK` frames, so no frame is padded in time; frames are zero-padded to the
    largest height and width. Each sequence gets the same boxes as :func:`track` on it alone.

    Args:
      frames_list: B arrays (T_i, H_i, W_i, 3) uint8 RGB.
      boxes: (B, 4) first-frame boxes ``[x, y, w, h]``.
      method, config, params: as for :func:`track` (params shared by all sequences).
      lanes: sequences tracked side by side (at most B); one compile per (lanes, H, W).
    Returns:
      B numpy arrays (T_i, 4) float32, each starting with its given box.
    """
    if len(frames_list) == 0:
        raise ValueError("track_many needs at least one sequence")
    if len(boxes) != len(frames_list):
        raise ValueError(f"{len(frames_list)} sequences but {len(boxes)} boxes")
    if lanes < 1:
        raise ValueError(f"track_many: lanes must be >= 1, got {lanes}")
    for i, f in enumerate(frames_list):
        _check_frames(f, what=f"sequence {i} frames")
    tracker, cfg, params = _setup(method, config, params)
    first = [check_box(b, f.shape[1:3], what=f"box of sequence {i}")
             for i, (b, f) in enumerate(zip(boxes, frames_list))]
    lanes = min(lanes, len(frames_list))
    schedule = _schedule(frames_list, first, lanes)
    frame_shape = (max(f.shape[1] for f in frames_list), max(f.shape[2] for f in frames_list), 3)
    carries = (driver.empty_carry(tracker, frame_shape, params, cfg=cfg),) * lanes
    # two frame buffers in turn: jax reads a buffer in place, so it is refilled only once the
    # chunk that reads it is done; ``held`` is the image size each slot's zero padding is right for
    buffers = [_aligned_frames((LANE_CHUNK, lanes, *frame_shape)) for _ in range(2)]
    held = np.full((2, LANE_CHUNK, lanes, 2), -1)
    outs = []
    for k, t0 in enumerate(range(0, len(schedule.slots.valid), LANE_CHUNK)):
        if k >= 2:
            jax.block_until_ready(outs[k - 2])
        _fill_chunk(buffers[k % 2], held[k % 2], t0, frames_list, schedule)
        chunk = jax.tree.map(lambda x: x[t0:t0 + LANE_CHUNK], schedule.slots)._replace(frames=buffers[k % 2])
        carries, out = driver.track_lanes(tracker, carries, jax.device_put(chunk), params, cfg=cfg)
        outs.append(out.box)
    lane_boxes = np.concatenate([np.asarray(o) for o in outs])  # (slots, lanes, 4)
    return [lane_boxes[t:t + schedule.lengths[i], b].copy() for i, (b, t) in sorted(schedule.offsets.items())]


class Timed(NamedTuple):
    """Boxes from :func:`track_timed` with the compile and tracking-only wall times."""

    boxes: np.ndarray     # (T, 4) float32 [x, y, w, h]
    compile_s: float      # first call minus second call, seconds
    track_s: float        # second call (frames already in memory, compiled), seconds

    @property
    def fps(self) -> float:
        """Tracking-only frames per second (frames after the first)."""
        return (len(self.boxes) - 1) / max(self.track_s, 1e-9)


def track_timed(frames: np.ndarray, box, method: str = "color", config=None, params=None) -> Timed:
    """:func:`track` twice on in-memory frames: the first call compiles (when the shape is new),
    the second is timed as tracking only. Both calls give the same boxes."""
    start = time.perf_counter()
    track(frames, box, method, config, params)
    first = time.perf_counter() - start
    start = time.perf_counter()
    boxes = track(frames, box, method, config, params)
    second = time.perf_counter() - start
    return Timed(boxes, max(first - second, 0.0), second)
