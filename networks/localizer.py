"""The Siamese localization network (dissertation 6.4), sized for a 2-core CPU.

Two windows, each twice a box, come in as 4-channel blocks (R, G, B, heat map): the target
window (the first frame's box) and the search window (around the previous box). One
convolutional tower with shared weights embeds each; the two embeddings, concatenated, go
through fully connected layers that regress the target's box in the search window, as
``[u0, v0, u1, v1]`` window fractions (GOTURN-like). The tower's first layers are the
pretrained backbone's stem and first three blocks, frozen (as GOTURN keeps its ImageNet
CaffeNet layers): trained from scratch on the 10 training sequences, an all-trained tower's
validation loss rose above that of not moving the box from the first check on. Three trained
convolutions on the stride-4 features plus the heat map (pooled to their grid) follow, on 48 x
48 inputs, so the localizer costs little beside the backbone (``benchmarks/concept_speed.py``
times both). The output is an offset from ``[0.25, 0.25, 0.75, 0.75]``, the box when nothing
moved.
"""
from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from jvtrack.networks import efficientnet

SIZE = 48  # input windows are SIZE x SIZE
CENTERED = (0.25, 0.25, 0.75, 0.75)  # the box of a window twice its size, in window fractions
FROZEN_BLOCKS = 3  # EfficientNet-Lite0's stem and first blocks read the RGB (stride 4, frozen)
POOL = 4  # the heat channel is averaged over POOL x POOL pixels to the features' grid
TOWER = ((3, 1, 48), (3, 2, 64), (3, 2, 64))  # (kernel, stride, channels) of the trained convs


def early_features(backbone, rgb):
    """The frozen first layers of the backbone: rgb (B, SIZE, SIZE, 3) in [0, 255] ->
    (B, SIZE / 4, SIZE / 4, 24) float32."""
    x = efficientnet.Stem().apply({"params": backbone["stem"]}, efficientnet.normalize(rgb))
    for i in range(FROZEN_BLOCKS):
        spec = efficientnet.BLOCKS[i]
        x = efficientnet.MBConv(spec).apply({"params": backbone[f"blocks_{i}"]}, x)
    return jax.lax.stop_gradient(x)


class Tower(nn.Module):
    """Embedding of (B, SIZE/4, SIZE/4, 25) features + heat -> (B, 576) (3 x 3 x 64)."""

    @nn.compact
    def __call__(self, x):
        for k, s, c in TOWER:
            x = jax.nn.relu(nn.Conv(c, (k, k), strides=(s, s), padding="SAME")(x))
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
    """``embed(features)`` (B, SIZE/4, SIZE/4, 25) -> (B, 576); ``regress(target_emb,
    search_emb)`` -> (B, 4); ``__call__(target, search)`` both."""

    def setup(self):
        self.tower = Tower()
        self.head = Head()

    def embed(self, features):
        return self.tower(features)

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


def _features(backbone, windows):
    """(B, SIZE, SIZE, 4) inputs -> (B, SIZE/4, SIZE/4, 25): frozen RGB features and the heat
    channel averaged to their grid."""
    rgb = (windows[..., :3] + 0.5) * 255.0
    b, h, w, _ = windows.shape
    heat = windows[..., 3].reshape(b, h // POOL, POOL, w // POOL, POOL).mean(axis=(2, 4))
    return jnp.concatenate([early_features(backbone, rgb), heat[..., None]], axis=-1)


def init(key):
    """Random localizer params (the trained part: He-initialized convolutions, zero last
    layer)."""
    x = jnp.zeros((1, SIZE // POOL, SIZE // POOL, 25), jnp.float32)
    return MODEL.init(key, x, x)["params"]


def shapes():
    """The params' structure as shape structs (to check a weights file against)."""
    return jax.eval_shape(init, jax.random.key(0))


def embed(weights, windows, backbone):
    """(B, SIZE, SIZE, 4) -> (B, 576) float32; ``backbone``: EfficientNet-Lite0 params (its
    first layers read the RGB)."""
    return MODEL.apply({"params": weights}, _features(backbone, windows), method=Localizer.embed)


def regress(weights, target_emb, search_emb):
    """Embeddings (B, 576) each -> (B, 4) ``[u0, v0, u1, v1]`` in search-window fractions."""
    return MODEL.apply({"params": weights}, target_emb, search_emb, method=Localizer.regress)


def apply(weights, target, search, backbone):
    """Windows (B, SIZE, SIZE, 4) each -> (B, 4) box in search-window fractions."""
    return MODEL.apply({"params": weights}, _features(backbone, target),
                       _features(backbone, search))
