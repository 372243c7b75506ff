"""The color tracker's fall-back on gray frames: the correlation filter.

Reading of 4.4 with 5.3: a first frame whose colors score at most 0.2 on the track-ability
check (eq. 4.3, "cannot be tracked") is one where, in the dissertation's words, "the algorithm
does not track the object [...] one needs to use more complicated descriptors". Where that
frame is also gray (:func:`jvtrack.trackers.color.init` decides), the color tracker follows
the target with the shared correlation filter (:mod:`jvtrack.kernels.correlation_filter`: the
gray level and the gradient orientations on cells of ``cell`` px, the vote tracker's filter
too) instead of its color models. The filter's window is ``ratio`` times the box per axis
(KCF's padding of 1.5: 2.5 times the box), resampled bilinearly to ``n x n`` px; the label is
a Gaussian of ``sigma`` box sides (KCF's 0.1).

Per frame (:func:`locate`) the filter answers the windows of the previous box scaled by each
of ``scales``; the highest peak gives the scale and, refined within its cell
(:func:`jvtrack.kernels.correlation_filter.refined_peak`), the center. The filter then learns
from that same window with its label on the peak (:func:`train_on`), as the vote tracker's
does, rather than from a window cropped again around the new box.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jvtrack.kernels import boxes, correlation_filter, crops


class Found(NamedTuple):
    """The filter's answer to one frame, and the window it was found in."""

    box: jnp.ndarray  # (4,) float32 image px: the previous box moved and scaled to the peak
    peak: jnp.ndarray  # () float32 the peak response at the best scale
    features: jnp.ndarray  # (C, m, m) float32 that scale's window features (m = n / cell)
    inside: jnp.ndarray  # (n, n) bool its in-image pixels
    center: jnp.ndarray  # (2,) float32 the peak in its window px


def _window(frame, box, image_hw, *, ratio, n, cell):
    """(C, n / cell, n / cell) features of the window ``ratio`` times the (4,) ``box``, the
    window's (4,) image box, and its (n, n) bool in-image mask."""
    wbox = boxes.scale(box, ratio)
    rgb, inside = crops.crop_resize(frame, wbox, out_hw=(n, n), image_hw=image_hw,
                                    channels_first=True, interpolation="linear")
    return correlation_filter.features(rgb, cell=cell), wbox, inside


def train(frame, box, image_hw, *, ratio, n, cell, sigma):
    """The filter of the window around the (4,) image-px ``box`` (its first frame)."""
    feats, _, inside = _window(frame, box, image_hw, ratio=ratio, n=n, cell=cell)
    return train_on(feats, inside, jnp.full((2,), (n - 1) / 2.0), ratio=ratio, cell=cell,
                    sigma=sigma)


def train_on(feats, inside, center, *, ratio, cell, sigma):
    """The filter of a window's (C, m, m) features, learned from its in-image cells (``inside``
    (n, n) bool), its label peaked at the window-px (2,) ``center`` with a spread of ``sigma``
    () box sides (the box spans m / ``ratio`` cells per axis)."""
    return correlation_filter.train_at(feats, inside, center, sigma=sigma * feats.shape[-1] / ratio,
                                       cell=cell)


def locate(filt, frame, box, image_hw, scales, *, ratio, n, cell, regularization) -> Found:
    """Where the filter finds the target around the (4,) previous ``box``, over the (S,) traced
    ``scales`` of the box."""
    found = []
    for k in range(scales.shape[0]):
        scaled = boxes.scale(box, scales[k])
        feats, wbox, inside = _window(frame, scaled, image_hw, ratio=ratio, n=n, cell=cell)
        response = correlation_filter.response(filt, feats, regularization=regularization)
        peak = correlation_filter.refined_peak(response)
        center = correlation_filter.from_cells(peak.center, cell=cell)
        image = boxes.points_to_image(center[None], wbox, out_hw=(n, n))[0]
        found.append(Found(boxes.from_center(image, scaled[2:]), peak.score, feats, inside,
                           center))
    found = jax.tree.map(lambda *x: jnp.stack(x), *found)
    return jax.tree.map(lambda x: x[jnp.argmax(found.peak)], found)
