"""The Siamese localization network (dissertation 6.4), sized for a 2-core CPU.

Two windows, each twice a box, come in as 4-channel blocks (R, G, B, heat map): the target
window (the first frame's box) and the search window (around the previous box). One
convolutional tower with shared weights embeds each; the two embeddings, concatenated, go
through fully connected layers that regress the target's box in the search window, as
``[u0, v0, u1, v1]`` window fractions (GOTURN-like; the paper's tower is CaffeNet-like, here
four stride-2 convolutions on 48 x 48 inputs keep a step at about a millisecond, and a
training step of 32 samples near a quarter of a second on this shared 2-core CPU). The output
is an offset from ``[0.25, 0.25, 0.75, 0.75]``, the box when nothing moved.
"""
from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

SIZE = 48  # input windows are SIZE x SIZE
CENTERED = (0.25, 0.25, 0.75, 0.75)  # the box of a window twice its size, in window fractions
TOWER = ((5, 16), (3, 32), (3, 64), (3, 64))  # (kernel, channels) of the stride-2 convolutions


class Tower(nn.Module):
    """Embedding of windows (B, SIZE, SIZE, 4) -> (B, 576) (3 x 3 x 64 features)."""

    @nn.compact
    def __call__(self, x):
        for k, c in TOWER:
            x = jax.nn.relu(nn.Conv(c, (k, k), strides=(2, 2), padding="SAME")(x))
        return x.reshape(x.shape[0], -1)


class Head(nn.Module):
    """Box regression from the two embeddings (B, 576) each -> (B, 4) window fractions."""

    @nn.compact
    def __call__(self, target, search):
        x = jnp.concatenate([target, search], axis=-1)
        x = jax.nn.relu(nn.Dense(512)(x))
        x = jax.nn.relu(nn.Dense(256)(x))
        delta = nn.Dense(4, kernel_init=nn.initializers.zeros)(x)
        return jnp.asarray(CENTERED, jnp.float32) + delta


class Localizer(nn.Module):
    """``embed(windows)`` (B, SIZE, SIZE, 4) -> (B, 576); ``regress(target_emb, search_emb)``
    -> (B, 4); ``__call__(target, search)`` both."""

    def setup(self):
        self.tower = Tower()
        self.head = Head()

    def embed(self, windows):
        return self.tower(windows)

    def regress(self, target_emb, search_emb):
        return self.head(target_emb, search_emb)

    def __call__(self, target, search):
        return self.regress(self.embed(target), self.embed(search))


MODEL = Localizer()


def window_input(rgb, heat):
    """The 4-channel input: rgb (..., S, S, 3) in [0, 255] and heat (..., S, S) in [0, 1] ->
    (..., S, S, 4) float32 (RGB scaled to [-0.5, 0.5])."""
    rgb = jnp.asarray(rgb, jnp.float32) / 255.0 - 0.5
    return jnp.concatenate([rgb, jnp.asarray(heat, jnp.float32)[..., None]], axis=-1)


def init(key):
    """Random localizer params (He-initialized convolutions, zero last layer)."""
    x = jnp.zeros((1, SIZE, SIZE, 4), jnp.float32)
    return MODEL.init(key, x, x)["params"]


def shapes():
    """The params' structure as shape structs (to check a weights file against)."""
    return jax.eval_shape(init, jax.random.key(0))


def embed(weights, windows):
    """(B, SIZE, SIZE, 4) -> (B, 576) float32."""
    return MODEL.apply({"params": weights}, windows, method=Localizer.embed)


def regress(weights, target_emb, search_emb):
    """Embeddings (B, 576) each -> (B, 4) ``[u0, v0, u1, v1]`` in search-window fractions."""
    return MODEL.apply({"params": weights}, target_emb, search_emb, method=Localizer.regress)


def apply(weights, target, search):
    """Windows (B, SIZE, SIZE, 4) each -> (B, 4) box in search-window fractions."""
    return MODEL.apply({"params": weights}, target, search)
