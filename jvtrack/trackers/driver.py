"""Run any init/step tracker over a sequence with ``lax.scan``, and over a batch with ``vmap``.

A tracker is a :class:`Tracker`: two pure functions and its defaults::

    init(frame, box, image_hw, cfg, params) -> state
    step(state, frame, image_hw, cfg, params) -> (state, out)

``frame`` is ``(H, W, 3)`` uint8 RGB, possibly zero-padded beyond the real image size
``image_hw`` (``(2,)`` int32 ``[height, width]``); ``box`` is ``(4,)`` float32 ``[x, y, w, h]``.
``cfg`` is a frozen, hashable dataclass (static: shapes and code paths); ``params`` a pytree of
float arrays (sweepable with ``vmap``). ``out`` is a NamedTuple with at least ``box`` (4,),
``score`` () (the performance measure Lambda) and ``lost`` () bool.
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


def _freeze(valid, new, old):
    """Keep ``old`` where ``valid`` is False (padding frames leave the carry untouched)."""
    return jax.tree.map(lambda n, o: jnp.where(valid, n, o), new, old)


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
    box = jnp.asarray(box, jnp.float32)
    state = tracker.init(frames[0], box, image_hw, cfg, params)

    def body(carry, inputs):
        state, last = carry
        frame, t = inputs
        new_state, out = tracker.step(state, frame, image_hw, cfg, params)
        valid = t < length
        state = _freeze(valid, new_state, state)
        out = _freeze(valid, out, last)
        return (state, out), out

    _, first_out = jax.eval_shape(lambda s: tracker.step(s, frames[1], image_hw, cfg, params), state)
    last0 = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), first_out)
    last0 = last0._replace(box=box)
    ts = jnp.arange(1, frames.shape[0], dtype=jnp.int32)
    _, outs = jax.lax.scan(body, (state, last0), (frames[1:], ts))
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
