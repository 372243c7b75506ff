"""The trained Siamese localizer's head (dissertation 6.4 read as SiamFC with an adjust layer).

Both windows go through the same frozen tower (EfficientNet-Lite0 to
:data:`jvtrack.networks.efficientnet.MID_BLOCK`, stride 16, 112 channels), as for the untrained
:mod:`jvtrack.networks.correlation`; here a small learned *adjust* layer, shared by both
branches, maps every cell's 112 features to 112 others before the normalized cross-correlation:

    adjust(x) = x W + b + relu(x U + c) V        (per cell, x (112,))

``W`` starts as the identity and ``V`` as zero, so the untrained head *is* the correlation
localizer, and training can only move it away from there where the loss says so. The response
is :func:`jvtrack.networks.correlation.response` of the adjusted maps, unchanged; the loss
reads it as logits ``gain * response + bias`` (two learned scalars that do not move the peak).
The concept tracker's ``"fused"`` localizer correlates the map and its adjusted version side by
side (:func:`fused`).

Reading of 6.4 chosen, and why: SiamFC's (Bertinetto et al. 2016) logistic loss on the
response map, with an adjust layer on the frozen features rather than a trained tower or
SiamRPN++'s depthwise cross-correlation with a mixing layer. The backbone stays frozen (its
stride-16 maps are computed once per training window and cached), so only this head trains,
in minutes on a CPU; the tracker's template, cosine window and three-scale search
(:mod:`~jvtrack.networks.correlation`) stay as they are, so the two localizers differ in the
features they correlate and nothing else. Labels: SiamFC's, a response element is positive
within ``POSITIVE_RADIUS`` (window fractions) of the true center, negative elsewhere, the two
classes weighted equally (:func:`logistic_loss`).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jvtrack.networks import correlation

CHANNELS = 112  # the stride-16 map's channels (efficientnet.BLOCKS[MID_BLOCK]), in and out
HIDDEN = 256  # width of the residual branch relu(x U + c) V
# SiamFC's positive radius (16 px of a ~64 px target) as a quarter box side; the window is twice
# the box, so a quarter side is 0.125 of the window
POSITIVE_RADIUS = 0.125


def init(key, *, hidden: int = HIDDEN) -> dict:
    """Head params: ``W`` (112, 112) identity, ``b`` zero, ``U`` (112, hidden) He-normal, ``c``
    zero, ``V`` (hidden, 112) zero; ``gain`` () 10 and ``bias`` () 0 (the logits' scale)."""
    u = jax.random.normal(key, (CHANNELS, hidden), jnp.float32) * jnp.sqrt(2.0 / CHANNELS)
    return {"W": jnp.eye(CHANNELS, dtype=jnp.float32), "b": jnp.zeros((CHANNELS,), jnp.float32),
            "U": u, "c": jnp.zeros((hidden,), jnp.float32),
            "V": jnp.zeros((hidden, CHANNELS), jnp.float32),
            "gain": jnp.asarray(10.0, jnp.float32), "bias": jnp.asarray(0.0, jnp.float32)}


def shapes() -> dict:
    """The params' structure as shape structs (to check a weights file against)."""
    return jax.eval_shape(init, jax.random.key(0))


def adjust(params, feats):
    """The adjust layer on a stride-16 map (..., 112) float32 -> (..., 112) float32 (module
    docstring's equation, per cell)."""
    if feats.shape[-1] != CHANNELS:
        raise ValueError(f"siamese.adjust: maps of {CHANNELS} channels expected, got "
                         f"{feats.shape}")
    hidden = jax.nn.relu(feats @ params["U"] + params["c"])
    return feats @ params["W"] + params["b"] + hidden @ params["V"]


def fused(params, feats):
    """The map (..., 224) float32 the fused localizer correlates: a stride-16 map (..., 112)
    beside its adjusted version (:func:`adjust`). The normalized cross-correlation of two such
    maps is ``(x . t + x' . t') / (|(x, x')| |(t, t')|)`` (``x'`` the adjusted cells), the
    untrained correlation's and the trained head's products added under one norm; with the
    untrained head (``x' = x``) it is the untrained correlation exactly."""
    return jnp.concatenate([feats, adjust(params, feats)], axis=-1)


def response(params, search, exemplar):
    """Response (h + 1, w + 1) in [-1, 1] of a search map (h, w, 112) to the exemplar window's
    map (h, w, 112) (both windows twice a box): the normalized cross-correlation
    (:func:`jvtrack.networks.correlation.response`) of the adjusted search map with the
    adjusted exemplar's template (its center half)."""
    templ = correlation.template(adjust(params, exemplar))
    return correlation.response(adjust(params, search), templ)


def labels(center, shape):
    """SiamFC's labels (h + 1, w + 1) bool of a response of ``shape``: True within
    ``POSITIVE_RADIUS`` window fractions of ``center`` ``[u, v]`` (2,) window fractions
    (element (i, j) sits at ``(j / w, i / h)``, :func:`jvtrack.networks.correlation.response`)."""
    n, m = shape
    v = jnp.arange(n, dtype=jnp.float32)[:, None] / (n - 1)
    u = jnp.arange(m, dtype=jnp.float32)[None, :] / (m - 1)
    return (u - center[0]) ** 2 + (v - center[1]) ** 2 <= POSITIVE_RADIUS ** 2


def logistic_loss(params, resp, center):
    """SiamFC's balanced logistic loss () float32 of one response (h + 1, w + 1) against the
    true center ``[u, v]`` (2,) window fractions: logits ``z = gain * resp + bias``, labels
    ``y = +-1`` (:func:`labels`), ``mean_pos log(1 + e^-z) / 2 + mean_neg log(1 + e^z) / 2``
    (a response with no positive element counts its negatives only)."""
    z = params["gain"] * resp + params["bias"]
    pos = labels(center, resp.shape)
    n_pos, n_neg = pos.sum(), (~pos).sum()
    loss_pos = jnp.where(pos, jax.nn.softplus(-z), 0.0).sum() / jnp.maximum(n_pos, 1)
    loss_neg = jnp.where(pos, 0.0, jax.nn.softplus(z)).sum() / jnp.maximum(n_neg, 1)
    return jnp.where(n_pos > 0, 0.5 * (loss_pos + loss_neg), loss_neg)
