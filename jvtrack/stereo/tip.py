"""The scalpel tip and the holder's orientation from the three LEDs (7.4-7.7).

    center = (L_r + L_g + L_b) / 3                        (7.4)
    T = (L_r - L_g) x (L_r - L_b)                          (7.5; the text's dot is the cross)
    T_normal = T / |T|                                     (7.6)
    tip = T_normal * D + center                            (7.7)

The holder frame (``holder_frame``): origin at the center, z = T_normal, x towards the red LED
(orthogonalized), y = z x x. A tip known in that frame (from a pivot calibration, ``pivot``)
generalizes (7.7): ``tip = center + R_holder @ tip_holder``; ``tip_holder = (0, 0, D)`` is (7.7)
exactly. All functions are pure jnp and broadcast over leading axes (..., 3, 3) of LEDs.
"""

from __future__ import annotations

import jax.numpy as jnp


def center(leds):
    """(..., 3) mean of the LEDs (..., 3, 3) [red, green, blue] (7.4)."""
    return jnp.mean(leds, axis=-2)


def normal(leds):
    """T (..., 3) of (7.5): (L_r - L_g) x (L_r - L_b); not normalized."""
    r, g, b = leds[..., 0, :], leds[..., 1, :], leds[..., 2, :]
    return jnp.cross(r - g, r - b)


def direction(leds):
    """T / |T| (..., 3) of (7.6); NaN for collinear LEDs."""
    t = normal(leds)
    return t / jnp.linalg.norm(t, axis=-1, keepdims=True)


def tip(leds, tip_offset):
    """Tip (..., 3) of (7.7): center + D T / |T|; tip_offset D () in the LEDs' unit."""
    return center(leds) + tip_offset * direction(leds)


def holder_frame(leds):
    """Holder -> world rotation (..., 3, 3) (columns x, y, z = T / |T|) and origin (..., 3)."""
    z = direction(leds)
    c = center(leds)
    x = leds[..., 0, :] - c
    x = x - jnp.sum(x * z, axis=-1, keepdims=True) * z
    x = x / jnp.linalg.norm(x, axis=-1, keepdims=True)
    y = jnp.cross(z, x)
    return jnp.stack([x, y, z], axis=-1), c


def tip_from_holder(leds, tip_holder):
    """Tip (..., 3) from the tip's holder-frame coordinates (3,): center + R tip_holder."""
    rot, c = holder_frame(leds)
    return c + jnp.einsum("...ij,j->...i", rot, tip_holder)
