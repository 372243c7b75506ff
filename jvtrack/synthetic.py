"""The embedded default sequence: deterministic, generated in memory, exact ground truth.

A non-rigid orange target (a star-shaped blob whose outline deforms over time, with darker
spots, and whose size changes by up to +-25 %) moves along a smooth Lissajous path on both axes
over a cluttered background (smooth colored noise plus random colored ellipses and bars). A
distractor of similar color (a redder hue, lower saturation, rounder shape, no spots) circles
the target and comes nearly into contact with it at 70 % of the sequence. A gray foreground
pillar partially occludes the target while it passes behind it, and a global illumination
change darkens the whole scene to 60 % and back. Mild per-frame sensor noise is added.

Ground truth: the axis-aligned pixel extent of the whole target as drawn, ``[x, y, w, h]`` with
``x`` the first and ``x + w - 1`` the last pixel column covered (same for rows), 0-based. Under
occlusion the box is still the full target extent (what is hidden behind the pillar included).
The target stays inside the image, so every frame has a valid box.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from jvtrack.sequences import Sequence

TARGET_RGB = np.array([235.0, 125.0, 35.0])  # orange, hue about 27 degrees
SPOT_RGB = np.array([150.0, 70.0, 20.0])  # darker spots on the target
DISTRACTOR_RGB = np.array([215.0, 95.0, 75.0])  # redder (about 8 degrees) and less saturated
PILLAR_RGB = np.array([110.0, 115.0, 120.0])


class SyntheticSequence(NamedTuple):
    frames: np.ndarray  # (T, H, W, 3) uint8 RGB
    boxes: np.ndarray  # (T, 4) float32 exact ground truth [x, y, w, h], 0-based px


def _background(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """(H, W, 3) float32 RGB clutter: smooth colored noise, random ellipses and bars."""
    gray = rng.uniform(60, 190, size=(height // 16 + 2, width // 16 + 2, 1))
    tint = rng.normal(0, 20, size=(height // 16 + 2, width // 16 + 2, 3))
    bg = cv2.resize(
        (gray + tint).astype(np.float32), (width, height), interpolation=cv2.INTER_CUBIC
    )
    fine = rng.normal(0, 12, size=(height // 2, width // 2, 1)).astype(np.float32)
    bg += cv2.resize(fine, (width, height), interpolation=cv2.INTER_LINEAR)[..., None]
    # Clutter colors: greens, blues, browns, yellows; none orange like the target.
    palette = np.array(
        [
            [60, 140, 70],
            [50, 90, 170],
            [120, 95, 70],
            [200, 190, 80],
            [150, 150, 150],
            [90, 60, 120],
        ]
    )
    for _ in range((height * width) // 2500):
        color = palette[rng.integers(len(palette))] + rng.normal(0, 15, 3)
        center = (int(rng.integers(width)), int(rng.integers(height)))
        if rng.random() < 0.6:
            axes = (int(rng.integers(4, 18)), int(rng.integers(4, 18)))
            cv2.ellipse(bg, center, axes, float(rng.uniform(0, 180)), 0, 360, color.tolist(), -1)
        else:
            size = (int(rng.integers(3, 30)), int(rng.integers(3, 30)))
            cv2.rectangle(
                bg, center, (center[0] + size[0], center[1] + size[1]), color.tolist(), -1
            )
    return bg


def _blob(cx, cy, radius, t, phase, wobble, height, width):
    """A star-shaped blob: the pixels whose distance to (cx, cy) is below a radius that varies
    with the angle and with time ``t`` (the deformation).

    Returns:
      ``(rows, cols, mask)``: the slices of the window that holds the blob, and its (h, w) bool
      mask there.
    """
    reach = radius * (1 + wobble) + 2
    r0, r1 = max(int(cy - reach), 0), min(int(cy + reach) + 2, height)
    c0, c1 = max(int(cx - reach), 0), min(int(cx + reach) + 2, width)
    dy, dx = np.mgrid[r0:r1, c0:c1].astype(np.float32)
    dx -= cx
    dy -= cy
    theta = np.arctan2(dy, dx)
    r = radius * (
        1
        + wobble * (0.6 * np.sin(2 * theta + 0.11 * t + phase) + 0.4 * np.cos(3 * theta - 0.07 * t))
    )
    return slice(r0, r1), slice(c0, c1), dx * dx + dy * dy <= r * r


def make_sequence(
    *, num_frames: int = 150, height: int = 240, width: int = 320, seed: int = 0
) -> SyntheticSequence:
    """Generate the synthetic sequence (same arguments give the same arrays).

    Args:
      num_frames: T, at least 2.
      height, width: frame size in px, at least 96 x 128.
      seed: seed of the background, clutter and noise.
    Returns:
      :class:`SyntheticSequence`: frames (T, H, W, 3) uint8 RGB, boxes (T, 4) float32.
    """
    if num_frames < 2 or height < 96 or width < 128:
        raise ValueError(
            "need num_frames >= 2 and a frame of at least 128x96; "
            f"got {num_frames}, {width}x{height}"
        )
    rng = np.random.default_rng(seed)
    bg = _background(rng, height, width)
    t = np.arange(num_frames, dtype=np.float64)
    u = t / max(num_frames - 1, 1)  # 0..1 over the sequence
    base = 0.09 * min(height, width)  # target radius before deformation and scaling
    scale = 1 + 0.25 * np.sin(2 * np.pi * 1.5 * u)
    margin = 1.28 * base * 1.25 + 2  # the largest target reach: it never leaves the image
    cx = width / 2 + (width / 2 - margin) * np.sin(2 * np.pi * 1.0 * u - 1.2)
    cy = height / 2 + (height / 2 - margin) * np.sin(2 * np.pi * 1.5 * u + 0.6)
    # The distractor circles the target, closing in to 1.8 radii (nearly touching) at 70 % of
    # the sequence; kept inside the image.
    reach = base * (1.8 + 4.0 * np.abs(u - 0.7) / 0.7)
    angle = 2 * np.pi * 0.6 * u + 0.5
    dcx = np.clip(cx + reach * np.cos(angle), margin, width - margin)
    dcy = np.clip(cy + reach * np.sin(angle), margin, height - margin)
    # The pillar stands where the target passes at 40 % of the sequence.
    k = int(round(0.4 * (num_frames - 1)))
    pillar_x0 = int(round(cx[k] - 0.3 * base))
    pillar = slice(max(pillar_x0, 0), max(pillar_x0, 0) + max(int(0.9 * base), 3))
    gain = 1 - 0.4 * np.sin(
        np.pi * np.clip((u - 0.5) / 0.4, 0, 1)
    )  # 1 -> 0.6 -> 1 over the second half
    spots_phase = rng.uniform(0, 2 * np.pi, 2)
    noise = rng.normal(0, 4, size=(4, height, width, 3)).astype(np.float32)  # sensor noise, cycled

    frames = np.empty((num_frames, height, width, 3), np.uint8)
    boxes = np.empty((num_frames, 4), np.float32)
    for i in range(num_frames):
        img = bg.copy()
        rows, cols, d = _blob(dcx[i], dcy[i], 0.9 * base, t[i], 2.0, 0.12, height, width)
        img[rows, cols][d] = DISTRACTOR_RGB
        radius = base * scale[i]
        rows, cols, m = _blob(cx[i], cy[i], radius, t[i], 0.0, 0.28, height, width)
        ys, xs = np.nonzero(m)
        boxes[i] = (
            xs.min() + cols.start,
            ys.min() + rows.start,
            xs.max() - xs.min() + 1,
            ys.max() - ys.min() + 1,
        )
        # Spots move and scale with the target (a texture in target coordinates).
        sy, sx = np.mgrid[rows, cols].astype(np.float32)
        spots = (
            np.sin(5 * (sx - cx[i]) / radius + spots_phase[0])
            * np.sin(5 * (sy - cy[i]) / radius + spots_phase[1])
            > 0.55
        )
        window = img[rows, cols]
        window[m] = TARGET_RGB
        window[m & spots] = SPOT_RGB
        img[:, pillar] = PILLAR_RGB
        img *= gain[i]
        img += noise[i % len(noise)]
        frames[i] = np.clip(img, 0, 255).astype(np.uint8)
    return SyntheticSequence(frames, boxes)


def synthetic_sequence(**kwargs) -> Sequence:
    """The synthetic sequence as a :class:`jvtrack.sequences.Sequence` with its frames in memory
    (``frames`` set; ``boxes`` float64 exact ground truth); keyword arguments as
    :func:`make_sequence`."""
    frames, boxes = make_sequence(**kwargs)
    return Sequence("synthetic", (), None, boxes.astype(np.float64), frames)


__all__ = ["SyntheticSequence", "make_sequence", "synthetic_sequence"]
