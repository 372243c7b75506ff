"""Class activation heat maps and the target concept (dissertation 6.2.2-6.3.3).

A class's *concept* is its row of the classifier's FC weights, ``W^n`` (1280,) (6.1); its heat
map on a feature map ``M`` (h, w, 1280) is ``H^n = sum_i W^n_i M_i`` (6.3). A target is a
new concept, a combination ``sum_n a_n W^n`` of the top-n classes of its crop (6.2), with
``a_n`` from how much of ``H^n``'s mass lies inside the target box (6.4).

Readings of the garbled equations (chosen so the text's statements hold; tested):
- Heat maps are rectified (``max(H, 0)``) before scoring: (6.4) divides by "the sum of all
  values", which is a mass only for non-negative maps.
- (6.4) ``S = (V_inside - V_outside) / V``; in a window twice the box, a uniform map gives
  ``S = -0.5`` (the box covers a quarter), as the text says. (6.5) rescales it:
  ``S_scale = (S + 0.5) * 2 / 3``, so uniform is 0 and all-inside is 1.
- The coefficients ``a_n`` are the rescaled scores: classes spread evenly add nothing, classes
  concentrated on the target add, classes concentrated outside it subtract (down to -1/3), which
  is the "strengthening the same feature parts and weakening the difference" of 6.2.2.
- The concept is divided by ``sum_n |a_n|``, so an old and a new concept blend (6.7) on one
  scale.
The heat map's cells are taken to tile the input window evenly (cell j of h spans window
fraction [j/h, (j+1)/h]); a box's coverage of a cell is the exact overlap of the two intervals.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

EPS = 1e-6


def heat_map(feats, concept):
    """Rectified class activation map: feats (h, w, C), concept (C,) -> (h, w) float32 >= 0."""
    return jax.nn.relu(jnp.dot(feats, concept))


def class_maps(feats, class_weights):
    """Rectified heat maps of several classes: feats (h, w, C), class_weights (n, C) ->
    (n, h, w)."""
    return jax.nn.relu(jnp.einsum("hwc,nc->nhw", feats, class_weights))


def coverage(rect, shape):
    """Fraction of each heat-map cell inside a rectangle.

    Args:
      rect: (4,) float ``[u0, v0, u1, v1]`` in window fractions (0..1 spans the window).
      shape: static ``(h, w)`` of the heat map.
    Returns:
      (h, w) float32 in [0, 1].
    """
    def axis(lo, hi, n):
        edges = jnp.arange(n + 1, dtype=jnp.float32) / n
        return jnp.clip(jnp.minimum(hi, edges[1:]) - jnp.maximum(lo, edges[:-1]), 0.0, None) * n

    return axis(rect[1], rect[3], shape[0])[:, None] * axis(rect[0], rect[2], shape[1])[None, :]


def inside_score(heat, cover):
    """(6.4) ``(V_inside - V_outside) / V`` of heat maps (..., h, w) for coverage (h, w): (...,)."""
    total = heat.sum(axis=(-2, -1))
    inside = (heat * cover).sum(axis=(-2, -1))
    return (2.0 * inside - total) / (total + EPS)


def rescale(score):
    """(6.5) ``(S + 0.5) * 2 / 3``: 0 for a uniform map in a window twice the box, 1 all inside."""
    return (score + 0.5) * (2.0 / 3.0)


def quality(feats, concept, rect):
    """Rescaled (6.4) score of ``concept``'s heat map for the box ``rect`` (window fractions):
    the tracking quality of 6.7. feats (h, w, C), concept (C,) -> () float32."""
    return heat_quality(heat_map(feats, concept), rect)


def heat_quality(heat, rect):
    """:func:`quality` of an already computed heat map (h, w) >= 0 for ``rect`` (4,)."""
    return rescale(inside_score(heat, coverage(rect, heat.shape)))


def target_concept(feats, class_weights, rect):
    """The target's concept from the classes ``class_weights`` (n, C) (6.2, 6.4, 6.5).

    Args:
      feats: (h, w, C) feature map of the window.
      class_weights: (n, C) FC rows of the top-n classes.
      rect: (4,) target box ``[u0, v0, u1, v1]`` in window fractions.
    Returns:
      ``(concept (C,), coefficients (n,))``: ``sum_n a_n W^n / sum_n |a_n|`` and the ``a_n``.
    """
    maps = class_maps(feats, class_weights)
    a = rescale(inside_score(maps, coverage(rect, maps.shape[1:])))
    concept = jnp.dot(a, class_weights) / (jnp.abs(a).sum() + EPS)
    return concept, a


def mass_center(heat):
    """Center of mass ``[u, v]`` (2,) float32 of a heat map (h, w) >= 0, in fractions of the
    window its cells tile (cell j of h spans [j/h, (j+1)/h]); the window's center if it is all
    zero."""
    h, w = heat.shape
    total = heat.sum() + EPS
    v = ((heat.sum(axis=1) * (jnp.arange(h) + 0.5)).sum() / h + 0.5 * EPS) / total
    u = ((heat.sum(axis=0) * (jnp.arange(w) + 0.5)).sum() / w + 0.5 * EPS) / total
    return jnp.stack([u, v]).astype(jnp.float32)


def top_classes(logits, n: int):
    """Indices (n,) int32 of the n highest logits (1000,) (n static)."""
    return jax.lax.top_k(logits, n)[1]
