"""Run any init/step tracker over a sequence with ``lax.scan``, and over a batch with ``vmap``.

A tracker is a :class:`Tracker`: two pure functions and its defaults::

    init(frame, box, image_hw, cfg, params) -> state
    step(state, frame, image_hw, cfg, params) -> (state, out)

``frame`` is ``(H, W, 3)`` uint8 RGB, possibly zero-padded beyond the real image size
``image_hw`` (``(2,)`` int32 ``[height, width]``); ``box`` is ``(4,)`` float32 ``[x, y, w, h]``.
``cfg`` is a frozen, hashable dataclass (static: shapes and code paths); ``params`` a pytree of
float arrays (sweepable with ``vmap``). ``out`` is a NamedTuple with at least ``box`` (4,),
``score`` () (the performance measure Lambda) and ``lost`` () bool.

Three entry points share one scan body: :func:`track_sequence` (a whole sequence in memory),
:func:`track_batch` (``vmap`` over a padded batch, which sweeps vmap again over settings) and
:func:`init_state` + :func:`track_chunk` (a stream of frames in fixed-size chunks, so decoding
overlaps tracking and nothing recompiles). For throughput over many sequences on a CPU,
:func:`jvtrack.track_many` runs :func:`track_sequence` in threads instead of one vmapped batch:
on XLA:CPU a vmapped step gives boxes up to 2.5 px away from the unbatched one (float
differences that tracking amplifies), and a vmapped step of six sequences costs as much per
sequence-frame as an unbatched one (measured on the six shared sequences), where threads use
every core.
"""
from __future__ import annotations

import functools
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp


class Tracker(NamedTuple):
    """A tracking method: its pure init/step pair and default configuration."""

    name: str
    init: Callable[..., Any]
    step: Callable[..., tuple[Any, Any]]
    default_cfg: Any
    default_params: Callable[[], Any]  # builds the default params pytree
    # trackability(frame, box, image_hw, cfg, params) -> trackability.Trackability (first frame)
    trackability: Callable[..., Any] | None = None


class Carry(NamedTuple):
    """The scan carry: the tracker state and the last real frame's output."""

    state: Any  # the tracker's state pytree
    last: Any   # the tracker's output NamedTuple of the last real frame


def _initial_carry(tracker, frame, box, image_hw, params, cfg) -> Carry:
    box = jnp.asarray(box, jnp.float32)
    state = tracker.init(frame, box, image_hw, cfg, params)
    _, out_shape = jax.eval_shape(lambda s: tracker.step(s, frame, image_hw, cfg, params), state)
    last = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), out_shape)
    return Carry(state, last._replace(box=box))


def _stepped(tracker, carry: Carry, frames, index, image_hw, params, cfg) -> Carry:
    """``step`` on the frame ``frames[index]``, for a ``lax.cond`` branch.

    The branch indexes the frame itself (as an operand the frame would be copied out first);
    ``image_hw`` comes in from outside (sliced inside the branch, it is re-sliced in every fused
    loop of the step: 1.5x the CPU time per frame, measured on the color tracker). With this,
    :func:`track_sequence` takes 0.87x the CPU time per frame of a scan over ``frames[1:]``
    that freezes padding frames with ``jnp.where`` (color tracker, six shared sequences)."""
    state, out = tracker.step(carry.state, frames[index], image_hw, cfg, params)
    return Carry(state, out)


def _scan(tracker, carry: Carry, frames, start, valid, image_hw, params, cfg):
    """Scan ``step`` over ``frames[start:]`` (frames (T, H, W, 3), ``start`` static); ``valid``
    (T - start,) bool marks real frames: padding frames leave the carry as it is (under ``vmap``
    the ``lax.cond`` becomes a select, as a ``jnp.where`` freeze would be)."""

    def body(carry, inputs):
        t, ok = inputs
        carry = jax.lax.cond(ok, lambda c: _stepped(tracker, c, frames, t, image_hw, params, cfg),
                             lambda c: c, carry)
        return carry, carry.last

    return jax.lax.scan(body, carry, (jnp.arange(start, frames.shape[0]), valid))


@functools.partial(jax.jit, static_argnames=("tracker", "cfg"))
def track_sequence(tracker: Tracker, frames, box, params, length, image_hw, *, cfg):
    """Track one (possibly padded) sequence.

    Args:
      frames: (T, H, W, 3) uint8 RGB; frames at index >= ``length`` are padding.
      box: (4,) float32 first-frame box ``[x, y, w, h]``, 0-based px.
      params: the tracker's params pytree.
      length: () int32 number of real frames.
      image_hw: (2,) int32 real ``[height, width]`` (<= the padded H, W).
    Returns:
      the tracker's output NamedTuple stacked over frames 1..T-1 (leading axis T-1). On padding
      frames the state is frozen and the output repeats the last real frame's.
    """
    carry = _initial_carry(tracker, frames[0], box, image_hw, params, cfg)
    valid = jnp.arange(1, frames.shape[0]) < length
    _, outs = _scan(tracker, carry, frames, 1, valid, image_hw, params, cfg)
    return outs


@functools.partial(jax.jit, static_argnames=("tracker", "cfg"))
def track_batch(tracker: Tracker, frames, boxes, params, lengths, image_hws, *, cfg):
    """:func:`track_sequence` vmapped over a padded batch.

    Args:
      frames: (B, T, H, W, 3) uint8, zero-padded; boxes: (B, 4); lengths: (B,) int32;
      image_hws: (B, 2) int32; params: one params pytree shared by the batch.
    Returns:
      outputs with leading axes (B, T-1).
    """
    run = lambda f, b, n, hw: track_sequence(tracker, f, b, params, n, hw, cfg=cfg)
    return jax.vmap(run)(frames, boxes, lengths, image_hws)


@functools.partial(jax.jit, static_argnames=("tracker", "cfg"))
def init_state(tracker: Tracker, frame, box, params, image_hw, *, cfg) -> Carry:
    """The carry for :func:`track_chunk` after the first frame (H, W, 3) with box (4,)."""
    return _initial_carry(tracker, frame, box, image_hw, params, cfg)


@functools.partial(jax.jit, static_argnames=("tracker", "cfg"))
def track_chunk(tracker: Tracker, carry: Carry, frames, num_valid, params, image_hw, *, cfg):
    """Advance ``carry`` over a chunk of frames (N, H, W, 3) of which the first ``num_valid``
    are real. Returns ``(carry, outs)`` with outputs stacked over the N frames."""
    valid = jnp.arange(frames.shape[0]) < num_valid
    return _scan(tracker, carry, frames, 0, valid, image_hw, params, cfg)
