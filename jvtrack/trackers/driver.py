"""Run any init/step tracker over a sequence with ``lax.scan``, and over a batch with ``vmap``.

A tracker is a :class:`Tracker`: pure functions and its defaults::

    init(frame, box, image_hw, *, config, params, weights) -> state
    step(state, frame, image_hw, *, config, params, weights) -> (state, out)
    trackability(frame, box, image_hw, *, config, params, weights) -> Trackability

``frame`` is ``(H, W, 3)`` uint8 RGB, possibly zero-padded beyond the real image size
``image_hw`` (``(2,)`` int32 ``[height, width]``); ``box`` is ``(4,)`` float32 ``[x, y, w, h]``
(:mod:`jvtrack.kernels.boxes`). ``config`` is a frozen, hashable dataclass (static: shapes and
code paths); ``params`` a NamedTuple of () float32 arrays (every field is broadcast when a sweep
vmaps over settings, so it never holds network weights); ``weights`` a pytree of arrays that is
not swept (network weights; None for the color and vote trackers). ``out`` is a NamedTuple with
at least ``box`` (4,), ``score`` () float32 (the performance measure: Lambda, or a concept's
quality), ``lost`` () bool and ``status`` () int32 (:data:`TRACKED`, :data:`PARTIAL`,
:data:`LOST`).

Three entry points share one scan body: :func:`track_sequence` (a whole sequence in memory),
:func:`track_batch` (``vmap`` over a padded batch, :func:`pad_batch` pads one; sharded over the
local devices when there are several) and
:func:`init_state` + :func:`track_chunk` (a stream of frames in fixed-size chunks, so decoding
overlaps tracking and nothing recompiles); :func:`track_chunk_bytes` reads a chunk's frames from
raw bytes at an offset, so the chunks of an array whose data is off a 64-byte boundary are read
in place. For throughput over many sequences on a CPU,
:func:`jvtrack.track_many` (and :func:`jvtrack.sweep`, over settings too) runs
:func:`track_sequence` in threads instead of one vmapped batch:
on XLA:CPU a vmapped step gives boxes that differ from the unbatched step's (float differences
that tracking amplifies) and costs as much per sequence-frame as an unbatched one, where threads
use every core and keep each sequence's one-by-one boxes (the thread count: decision record
"track_many and sweep: threads = usable cores + 1").
"""
from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

TRACKED, PARTIAL, LOST = 0, 1, 2  # ``out.status`` codes (PARTIAL: the color tracker's 4.2.5)


class Tracker(NamedTuple):
    """A tracking method: its pure init/step pair and defaults (see the module docstring)."""

    name: str
    init: Callable[..., Any]
    step: Callable[..., tuple[Any, Any]]
    default_config: Any
    default_params: Callable[[], Any]  # builds the default params pytree
    # trackability(frame, box, image_hw, *, config, params, weights) -> Trackability (frame 1)
    trackability: Callable[..., Any] | None = None
    load_weights: Callable[[], Any] | None = None  # builds the weights pytree; None: no weights
    # batch_config(config, states) -> config: the config a vmapped batch steps with, given its
    # batched init states (e.g. one without a branch no sequence takes; a batched lax.cond
    # computes both); None: config as given
    batch_config: Callable[[Any, Any], Any] | None = None


def initial_output(out, box):
    """The output row of frame 0 (the initialization), shaped like ``out`` (one frame's output):
    the given ``box``, ``score`` 1 (the model compared with itself), ``lost`` False, ``status``
    :data:`TRACKED`, every other field 0."""
    zeros = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), out)
    return zeros._replace(box=jnp.asarray(box, jnp.float32), score=jnp.ones_like(zeros.score),
                          status=jnp.full_like(zeros.status, TRACKED))


def params_from(cls, defaults: dict, overrides: dict):
    """``cls`` (a NamedTuple of () float32 fields) of ``defaults`` with ``overrides`` replacing
    fields; ValueError naming any field ``cls`` does not have."""
    unknown = set(overrides) - set(defaults)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} fields: {sorted(unknown)}")
    values = {**defaults, **overrides}
    return cls(**{k: jnp.asarray(v, jnp.float32) for k, v in values.items()})


class Carry(NamedTuple):
    """The scan carry: the tracker state and the last real frame's output."""

    state: Any  # the tracker's state pytree
    last: Any   # the tracker's output NamedTuple of the last real frame


def _initial_carry(tracker, frame, box, image_hw, options) -> Carry:
    box = jnp.asarray(box, jnp.float32)
    state = tracker.init(frame, box, image_hw, **options)
    _, out_shape = jax.eval_shape(lambda s: tracker.step(s, frame, image_hw, **options), state)
    return Carry(state, initial_output(out_shape, box))


def _stepped(tracker, carry: Carry, frame_at, index, image_hw, options) -> Carry:
    """``step`` on the frame ``frame_at(index)``, for a ``lax.cond`` branch.

    The branch reads the frame itself (as an operand the frame would be copied out first);
    ``image_hw`` comes in from outside (sliced inside the branch, it is re-sliced in every fused
    loop of the step, which costs CPU time on every frame). In this form :func:`track_sequence`
    takes less CPU time per frame than a scan over ``frames[1:]`` that freezes padding frames
    with ``jnp.where`` (both measured on the color tracker)."""
    state, out = tracker.step(carry.state, frame_at(index), image_hw, **options)
    return Carry(state, out)


def _scan(tracker, carry: Carry, frame_at, indices, valid, image_hw, options):
    """Scan ``step`` over the frames ``frame_at(t)`` for ``t`` in ``indices`` (a static range);
    ``valid`` (len(indices),) bool marks real frames: padding frames leave the carry as it is
    (under ``vmap`` the ``lax.cond`` becomes a select, as a ``jnp.where`` freeze would be);
    ``options`` holds the keyword arguments ``config``, ``params``, ``weights`` of init and
    step."""

    def body(carry, inputs):
        t, ok = inputs
        carry = jax.lax.cond(ok, lambda c: _stepped(tracker, c, frame_at, t, image_hw, options),
                             lambda c: c, carry)
        return carry, carry.last

    return jax.lax.scan(body, carry, (jnp.asarray(indices, jnp.int32), valid))


def _options(config, params, weights) -> dict:
    return dict(config=config, params=params, weights=weights)


@functools.partial(jax.jit, static_argnames=("tracker", "config"))
def track_sequence(tracker: Tracker, frames, box, length, image_hw, *, config, params,
                   weights=None):
    """Track one (possibly padded) sequence.

    Args:
      tracker: a :class:`Tracker` (static).
      frames: (T, H, W, 3) uint8 RGB; frames at index >= ``length`` are padding.
      box: (4,) float32 first-frame box ``[x, y, w, h]``, 0-based px.
      length: () int32 number of real frames.
      image_hw: (2,) int32 real ``[height, width]`` (<= the padded H, W).
      config: the tracker's static configuration; params: its params pytree; weights: its
        weights pytree (or None).
    Returns:
      the tracker's output NamedTuple stacked over frames 1..T-1 (leading axis T-1). On padding
      frames the state is frozen and the output repeats the last real frame's.
    """
    options = _options(config, params, weights)
    carry = _initial_carry(tracker, frames[0], box, image_hw, options)
    valid = jnp.arange(1, frames.shape[0]) < length
    _, outs = _scan(tracker, carry, lambda t: frames[t], range(1, frames.shape[0]), valid,
                    image_hw, options)
    return outs


def _vmapped(tracker, frames, boxes, lengths, image_hws, config, params, weights):
    def run(f, b, n, hw):
        return track_sequence(tracker, f, b, n, hw, config=config, params=params, weights=weights)

    return jax.vmap(run)(frames, boxes, lengths, image_hws)


@functools.partial(jax.jit, static_argnames=("tracker", "config"))
def _init_batch(tracker, first_frames, boxes, image_hws, *, config, params, weights):
    """The batch's init states, vmapped over its (B, H, W, 3) first frames."""
    def init(f, b, hw):
        return tracker.init(f, jnp.asarray(b, jnp.float32), hw, config=config, params=params,
                            weights=weights)

    return jax.vmap(init)(first_frames, boxes, image_hws)


@functools.partial(jax.jit, static_argnames=("tracker", "config"))
def _track_batch_one_device(tracker, frames, boxes, lengths, image_hws, *, config, params,
                            weights):
    return _vmapped(tracker, frames, boxes, lengths, image_hws, config, params, weights)


BATCH_AXIS = "batch"  # the mesh axis :func:`track_batch` shards the batch over


@functools.partial(jax.jit, static_argnames=("tracker", "config", "mesh"))
def _track_batch_sharded(tracker, frames, boxes, lengths, image_hws, *, config, params, weights,
                         mesh):
    """The vmapped batch under ``shard_map``: each device of ``mesh`` runs the vmapped scan on
    its slice of the batch axis (B divisible by the device count, no communication); params
    and weights are replicated."""
    batched = jax.sharding.PartitionSpec(BATCH_AXIS)
    replicated = jax.sharding.PartitionSpec()

    def local(f, b, n, hw, p, w):
        return _vmapped(tracker, f, b, n, hw, config, p, w)

    # check_vma off: the trackers' loop carries start from unsharded constants, and no
    # collective runs, so the per-device values need no varying-axis types
    return jax.shard_map(local, mesh=mesh, in_specs=(batched,) * 4 + (replicated,) * 2,
                         out_specs=batched, check_vma=False)(frames, boxes, lengths, image_hws,
                                                             params, weights)


def _pad_with_first(array, extra: int):
    """``array`` with ``extra`` copies of its first row appended (numpy stays numpy, so that
    ``device_put`` sends each device only its shard)."""
    xp = jnp if isinstance(array, jax.Array) else np
    return xp.concatenate([array, xp.repeat(array[:1], extra, 0)])


def track_batch(tracker: Tracker, frames, boxes, lengths, image_hws, *, config, params,
                weights=None):
    """:func:`track_sequence` vmapped over a padded batch, sharded over the local devices.

    With more than one local device (``jax.local_devices()``: GPUs, or CPU devices made with
    ``XLA_FLAGS=--xla_force_host_platform_device_count=N``), the batch axis is split over a
    one-axis ``jax.sharding.Mesh`` of them, each device tracking its share; a batch that is not
    a multiple of the device count is padded with copies of its first sequence, whose outputs
    are dropped. On one device it is the vmapped scan alone. A tracker with a ``batch_config``
    first initializes the batch (one more compiled program) and steps with the config it
    returns for those states.

    Args:
      frames: (B, T, H, W, 3) uint8, zero-padded; boxes: (B, 4); lengths: (B,) int32;
      image_hws: (B, 2) int32; config, params, weights: shared by the batch (not vmapped).
    Returns:
      outputs with leading axes (B, T-1).
    """
    if tracker.batch_config is not None:
        states = _init_batch(tracker, frames[:, 0], boxes, image_hws, config=config,
                             params=params, weights=weights)
        config = tracker.batch_config(config, states)
    devices = jax.local_devices()
    if len(devices) == 1:
        return _track_batch_one_device(tracker, frames, boxes, lengths, image_hws,
                                       config=config, params=params, weights=weights)
    size = len(frames)
    extra = -size % len(devices)
    batched = [a if isinstance(a, jax.Array) else np.asarray(a)
               for a in (frames, boxes, lengths, image_hws)]
    if extra:
        batched = [_pad_with_first(a, extra) for a in batched]
    mesh = jax.sharding.Mesh(np.array(devices), (BATCH_AXIS,))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(BATCH_AXIS))
    batched = [jax.device_put(a, sharding) for a in batched]
    outs = _track_batch_sharded(tracker, *batched, config=config, params=params,
                                weights=weights, mesh=mesh)
    return jax.tree.map(lambda a: a[:size], outs) if extra else outs


def pad_batch(frame_list, box_list):
    """Zero-pad sequences to one batch for :func:`track_batch`.

    Args:
      frame_list: B arrays (T_i, H_i, W_i, 3) uint8; box_list: B ground-truth arrays (T_i, 4).
    Returns:
      ``(frames (B, T, H, W, 3) uint8, gts (B, T, 4) float32 NaN-padded, lengths (B,) int32,
      image_hws (B, 2) int32)`` numpy arrays, with T, H, W the largest of the batch.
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


@functools.partial(jax.jit, static_argnames=("tracker", "config"))
def check_trackability(tracker: Tracker, frame, box, image_hw, *, config, params, weights=None):
    """``tracker.trackability`` on a first frame (H, W, 3) with box (4,), compiled once per
    tracker, config and frame shape (a first call compiles faster than the check runs op by op:
    the concept tracker's network most of all)."""
    return tracker.trackability(frame, box, image_hw, config=config, params=params,
                                weights=weights)


@functools.partial(jax.jit, static_argnames=("tracker", "config"))
def init_state(tracker: Tracker, frame, box, image_hw, *, config, params, weights=None) -> Carry:
    """The carry for :func:`track_chunk` after the first frame (H, W, 3) with box (4,)."""
    return _initial_carry(tracker, frame, box, image_hw, _options(config, params, weights))


@functools.partial(jax.jit, static_argnames=("tracker", "config"))
def track_chunk(tracker: Tracker, carry: Carry, frames, num_valid, image_hw, *, config, params,
                weights=None):
    """Advance ``carry`` over a chunk of frames (N, H, W, 3) of which the first ``num_valid``
    are real. Returns ``(carry, outs)`` with outputs stacked over the N frames."""
    valid = jnp.arange(frames.shape[0]) < num_valid
    return _scan(tracker, carry, lambda t: frames[t], range(frames.shape[0]), valid, image_hw,
                 _options(config, params, weights))


@functools.partial(jax.jit, static_argnames=("tracker", "config", "frame_shape"))
def track_chunk_bytes(tracker: Tracker, carry: Carry, data, offset, num_valid, image_hw, *,
                      frame_shape, config, params, weights=None):
    """:func:`track_chunk` on N frames read from raw bytes.

    Args:
      data: (N * F + 64,) uint8 with F the bytes of one frame of ``frame_shape`` (H, W, 3),
        static: frame k of the chunk is ``data[offset + k * F:][:F]`` in C order. The 64 spare
        bytes let ``data`` be a view that starts on the 64-byte boundary at or before the first
        frame, which XLA reads in place whatever the frames' own alignment.
      offset: () int32 in [0, 64).
      num_valid: () int32, the first ``num_valid`` frames are real.
    Returns:
      ``(carry, outs)`` as :func:`track_chunk`.
    """
    size = math.prod(frame_shape)
    count = (data.shape[0] - 64) // size

    def frame_at(k):
        return jax.lax.dynamic_slice(data, (offset + k * size,), (size,)).reshape(frame_shape)

    valid = jnp.arange(count) < num_valid
    return _scan(tracker, carry, frame_at, range(count), valid, image_hw,
                 _options(config, params, weights))
