"""Weighted histograms over flat bin indices, and their back-projection onto images."""
from __future__ import annotations

import jax.numpy as jnp


def weighted_histogram(index, weights, *, num_bins):
    """Sum of ``weights`` per bin (``numpy.bincount(index, weights, minlength=num_bins)``).

    Several histograms over the same bins come from one call when ``weights`` has a trailing
    channel axis.

    Args:
      index: int array of flat bin indices in [0, num_bins) (any shape S).
      weights: float array of shape S, or S + (C,) for C histograms at once.
      num_bins: static int.
    Returns:
      (num_bins,) float32, or (num_bins, C) when weights has the channel axis.
    """
    index = jnp.asarray(index, jnp.int32)
    weights = jnp.asarray(weights, jnp.float32)
    if weights.shape == index.shape:
        channels = ()
    elif weights.shape[:-1] == index.shape:
        channels = weights.shape[-1:]
    else:
        raise ValueError(f"index {index.shape} and weights {weights.shape} must match")
    flat_index = index.reshape(-1)

    def one(w):
        return jnp.zeros((num_bins,), jnp.float32).at[flat_index].add(w.reshape(-1), mode="drop")

    if not channels:
        return one(weights)
    # one scalar scatter per channel: on XLA:CPU faster than one scatter of C-vectors, whose
    # stacked weights get computed C times over per pixel (bin sums in the same order)
    return jnp.stack([one(weights[..., c]) for c in range(channels[0])], axis=-1)


def backproject(hist, index):
    """The histogram value of each pixel's bin: ``hist[index]``.

    Args:
      hist: (num_bins,) float.
      index: int array (any shape) of flat bin indices in [0, num_bins).
    Returns:
      index.shape float32.
    """
    return jnp.take(jnp.asarray(hist, jnp.float32), index, mode="clip")
