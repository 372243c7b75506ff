"""Pixel descriptors that exist on every input: intensity, gradient orientation and magnitude.

Hue and saturation carry nothing on gray footage (R = G = B: saturation 0, hue undefined) and
little on nearly colourless footage; intensity and the gradient exist on every input. The three
planes, each in [0, 1], are:

- intensity ``I = (0.299 R + 0.587 G + 0.114 B) / 255`` (ITU-R BT.601, as
  ``cv2.COLOR_RGB2GRAY``);
- unsigned gradient orientation ``theta / pi`` in [0, 1), ``theta = atan2(g_y, g_x) mod pi``
  (the orientation of an edge, whichever side is the brighter one; the generalized Hough
  transform's R-table index), with ``g_x, g_y`` the central differences of ``I`` (edge pixels
  repeated at the border); 0 where the gradient is 0;
- gradient magnitude ``m / (m + mean(m))`` in [0, 1), ``m = sqrt(g_x^2 + g_y^2)`` and
  ``mean(m)`` over the window: 0 on flat pixels, 1/2 at the window's mean contrast, so that a
  global change of contrast does not move pixels between levels.

:func:`gradient_bin_index` quantizes them as :func:`jvtrack.kernels.color_space.rgb_bin_index`
quantizes H, S and V, into the same number of flat bins, so a tracker's histograms and cells
keep their shapes whichever descriptor it reads.
"""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jvtrack.kernels.color_space import flat_bin_index

LUMA = (0.299, 0.587, 0.114)  # ITU-R BT.601 weights of R, G, B (cv2.COLOR_RGB2GRAY)


def planes(rgb, *, channel_axis=-1):
    """Intensity, gradient orientation and gradient magnitude planes of an RGB window.

    Args:
      rgb: uint8 or float RGB in [0, 255], (H, W) pixels and 3 channels on ``channel_axis``
        (static): (H, W, 3) or (3, H, W).
    Returns:
      three (H, W) float32 planes in [0, 1]: intensity, orientation / pi, magnitude (see the
      module docstring).
    """
    rgb = jnp.moveaxis(jnp.asarray(rgb, jnp.float32), channel_axis, 0)
    if rgb.ndim != 3 or rgb.shape[0] != 3:
        raise ValueError(f"intensity_gradient.planes: need an (H, W) image with 3 channels on "
                         f"axis {channel_axis}, got {rgb.shape}")
    intensity = (LUMA[0] * rgb[0] + LUMA[1] * rgb[1] + LUMA[2] * rgb[2]) / 255.0
    padded = jnp.pad(intensity, 1, mode="edge")
    gx = 0.5 * (padded[1:-1, 2:] - padded[1:-1, :-2])
    gy = 0.5 * (padded[2:, 1:-1] - padded[:-2, 1:-1])
    magnitude = jnp.sqrt(gx * gx + gy * gy)
    orientation = jnp.mod(jnp.arctan2(gy, gx), np.pi) / np.pi
    orientation = jnp.where(orientation >= 1.0, 0.0, orientation)  # mod may round up to pi
    mean = jnp.mean(magnitude)
    contrast = magnitude / jnp.maximum(magnitude + mean, 1e-12)
    return intensity, orientation, contrast


def gradient_bin_index(rgb, *, bins, channel_axis=-1):
    """Flat bin of each pixel's (intensity, orientation, magnitude), ``bins[k]`` uniform levels
    of each plane of :func:`planes`
    (:func:`jvtrack.kernels.color_space.flat_bin_index`).

    Args:
      rgb: as :func:`planes`.
      bins: (3,) static ints, levels of intensity, orientation and magnitude.
    Returns:
      (H, W) int32 flat index ``(i_I * bins[1] + i_theta) * bins[2] + i_m`` in
      [0, prod(bins)).
    """
    return flat_bin_index(*planes(rgb, channel_axis=channel_axis), bins)


__all__ = ["LUMA", "gradient_bin_index", "planes"]
