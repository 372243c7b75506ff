"""The Siamese head's training: one optax step lowers the loss on a fixed batch, the color
augmentation, and a run writes its files, loads as the tracker's head and resumes."""
import dataclasses
import json

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from jvtrack import cli
from jvtrack.networks import siamese
from jvtrack.trackers import concept
from jvtrack.training import pairs
from jvtrack.training import siamese as siamese_training


def _shifted_pairs(n, seed=0):
    """Pairs of smooth random 12 x 12 maps whose search map is the exemplar's moved by a few
    cells (noise added): the true center is the exemplar's center moved the same way."""
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(n, 16, 16, siamese.CHANNELS))
    base = sum(np.roll(base, (dy, dx), axis=(1, 2)) for dy in (-1, 0, 1) for dx in (-1, 0, 1))
    exemplar = base[:, 2:14, 2:14]
    shifts = rng.integers(-2, 3, (n, 2))  # cells (x, y)
    search = np.stack([base[i, 2 - sy:14 - sy, 2 - sx:14 - sx]
                       for i, (sx, sy) in enumerate(shifts)])
    search = search + rng.normal(scale=1.0, size=search.shape)
    center = (0.5 + shifts / 12.0).astype(np.float32)
    return pairs.Pairs(jnp.asarray(exemplar, jnp.float16), jnp.asarray(search, jnp.float16),
                       jnp.asarray(center), jnp.arange(n, dtype=jnp.int32))


def test_one_step_lowers_the_loss():
    data = _shifted_pairs(16)
    index = jnp.arange(16)
    params = siamese.init(jax.random.key(0))
    # the residual branch on, so that every parameter has a gradient
    params = dict(params, V=jax.random.normal(jax.random.key(1), params["V"].shape) * 0.01)
    # jitted, as train_step runs them; one compiled loss serves both steps below
    batch_loss = jax.jit(siamese_training.batch_loss)
    loss, grads = jax.jit(jax.value_and_grad(siamese_training.batch_loss))(params, data, index)
    assert all(float(jnp.abs(g).max()) > 0 for g in jax.tree.leaves(grads))
    optimizer = optax.adam(1e-3)
    updates, _ = optimizer.update(grads, optimizer.init(params), params)
    after = batch_loss(optax.apply_updates(params, updates), data, index)
    assert float(after) < float(loss)
    # a step the other way raises it
    against = jax.tree.map(lambda p, u: p - u, params, updates)
    assert float(batch_loss(against, data, index)) > float(loss)


def test_color_jitter():
    rgb = jnp.asarray(np.random.default_rng(0).uniform(0, 255, (8, 8, 3)), jnp.float32)
    gray = pairs.color_jitter(jax.random.key(0), rgb, gray_fraction=1.0)
    want = np.asarray(rgb) @ np.asarray(pairs.LUMA)
    np.testing.assert_allclose(gray, np.repeat(want[..., None], 3, axis=-1), rtol=1e-5)
    np.testing.assert_allclose(gray[..., 0], cv2.cvtColor(np.asarray(rgb), cv2.COLOR_RGB2GRAY),
                               atol=0.05)
    cast = np.asarray(pairs.color_jitter(jax.random.key(1), rgb, gray_fraction=0.0))
    gains = cast / np.asarray(rgb)
    unclipped = cast < 255
    for c in range(3):  # one gain per channel, near 1
        g = gains[..., c][unclipped[..., c]]
        np.testing.assert_allclose(g, g[0], rtol=1e-5)
        assert abs(np.log(g[0])) < 5 * pairs.COLOR_SIGMA
    assert not np.allclose(gains[0, 0, 0], gains[0, 0, 1])


SMALL = concept.ConceptConfig(n=10, backbone_size=64)


def test_train_writes_files_and_resumes(tmp_path, monkeypatch, backbone, three_sequences):
    out = tmp_path / "out"
    settings = siamese_training.SiameseSettings(steps=4, batch=4, val_every=2, per_frame=1)
    result = siamese_training.train(three_sequences, out, settings=settings, config=SMALL,
                                    backbone=backbone, progress=False)
    for name in ("siamese.npz", "checkpoint.npz", "history.json", "loss.png",
                 "cache/train.npz", "cache/val.npz"):
        assert (out / name).is_file(), name
    h = result.history
    assert h["train_sequences"] == ["a", "b"] and h["val_sequences"] == ["c"]
    assert h["step"] == [2, 4] and len(h["val"]) == 2 and h["still"] >= 0
    weights = concept.load_weights(siamese_path=out / "siamese.npz")
    assert jax.tree.structure(weights.siamese) == jax.tree.structure(siamese.shapes())
    monkeypatch.setattr(pairs, "build", lambda *a, **k: pytest.fail("pairs rebuilt"))
    again = siamese_training.train(three_sequences, out,
                                   settings=dataclasses.replace(settings, steps=6),
                                   config=SMALL, backbone=backbone, progress=False)
    assert again.history["step"] == [2, 4, 6]
    assert json.loads((out / "history.json").read_text())["step"] == [2, 4, 6]


def test_cli_kind(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    code = cli.main(argv=["train-localizer", "--kind", "siamese", "--data", str(empty),
                          "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("jvtrack train-localizer: error: training data: ")
    with pytest.raises(SystemExit):
        cli.main(argv=["train-localizer", "--kind", "gru", "--data", str(empty), "--out", "o"])
