"""The localizer's training: the loss falls, a run writes its files and resumes from its
checkpoint, and bad training folders get clear errors."""
import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack import cli
from jvtrack.networks import localizer
from jvtrack.trackers import concept
from jvtrack.training import dataset, loop, sampler


def _square_samples(n, seed=0):
    """Samples whose search window holds a bright square (also marked in the heat map) where
    the true box is: the localizer can learn it."""
    rng = np.random.default_rng(seed)
    s = localizer.SIZE
    rect = np.empty((n, 4), np.float32)
    rgb = rng.integers(0, 60, (n, s, s, 3)).astype(np.uint8)
    heat = np.zeros((n, 6, 6), np.float32)
    for i in range(n):
        w, h = rng.uniform(0.35, 0.65, 2)
        u0, v0 = 0.5 - w / 2 + rng.uniform(-0.15, 0.15), 0.5 - h / 2 + rng.uniform(-0.15, 0.15)
        rect[i] = u0, v0, u0 + w, v0 + h
        x0, y0, x1, y1 = np.round(rect[i] * s).astype(int)
        rgb[i, y0:y1, x0:x1] = 230
        hx0, hy0, hx1, hy1 = np.round(rect[i] * 6).astype(int)
        heat[i, hy0:hy1, hx0:hx1] = 1.0
    target_rgb = np.zeros((1, s, s, 3), np.uint8)
    target_rgb[0, s // 4:3 * s // 4, s // 4:3 * s // 4] = 230
    target_heat = np.zeros((1, 6, 6), np.float32)
    target_heat[0, 2:4, 2:4] = 1.0
    host = dataset.Samples(target_rgb, target_heat, rgb, heat, rect, np.zeros(n, np.int32))
    return dataset.Samples(*(jnp.asarray(x) for x in host))


def test_loss_falls(backbone):
    train, val = _square_samples(256), _square_samples(64, seed=1)
    settings = loop.TrainSettings(steps=60, batch=16, learning_rate=3e-3)
    optimizer = loop.make_optimizer(settings)
    params = localizer.init(jax.random.key(0))
    state = optimizer.init(params)
    before, still = loop.evaluate(params, backbone, val)
    assert before == pytest.approx(still, rel=1e-5)  # the zero last layer: the unmoved box
    for step in range(settings.steps):
        params, state, _ = loop._train_step(params, state, jax.random.key(step),
                                            backbone=backbone, data=train,
                                            optimizer=optimizer, batch=settings.batch)
    after, _ = loop.evaluate(params, backbone, val)
    assert after < 0.7 * before, (before, after)


def test_resampled_window():
    """Resampling a cached window around its true box: with no motion the window twice the
    true box; a shift moves the box the other way in the new window's fractions."""
    s = localizer.SIZE
    x = jnp.asarray(np.random.default_rng(0).random((s, s, 4)), jnp.float32)
    rect = jnp.asarray([0.25, 0.25, 0.75, 0.75], jnp.float32)
    still = sampler.Motion(jnp.zeros(2), jnp.ones(2))
    same, same_rect = loop._resampled(x, rect, still)
    np.testing.assert_allclose(same, x, atol=1e-5)
    np.testing.assert_allclose(same_rect, rect, atol=1e-6)
    moved = sampler.Motion(jnp.asarray([0.25, 0.0]), jnp.asarray([1.0, 0.5]))
    img, r = loop._resampled(x, rect, moved)
    # the window center moved right by a quarter box (an eighth of the window), its height halved
    np.testing.assert_allclose(r, [0.125, 0.0, 0.625, 1.0], atol=1e-5)
    # new window [6, 12, 48, 24] in cached px: columns j read j + 6, rows i read 11.75 + i / 2
    ys = 11.75 + 0.5 * np.arange(s)
    lo = np.floor(ys).astype(int)
    f = (ys - lo)[:, None]
    xn = np.asarray(x[..., 0])
    want = xn[lo, 6:] * (1 - f) + xn[lo + 1, 6:] * f
    np.testing.assert_allclose(img[:, : s - 6, 0], want, atol=1e-5)


SMALL = concept.ConceptConfig(n=10, backbone_size=64)


def test_train_writes_files_and_resumes(tmp_path, monkeypatch, backbone, three_sequences):
    data = three_sequences
    out = tmp_path / "out"
    settings = loop.TrainSettings(steps=4, batch=4, val_every=2, per_frame=1)
    result = loop.train(data, out, settings=settings, config=SMALL, backbone=backbone,
                        progress=False)
    for name in ("localizer.npz", "checkpoint.npz", "history.json", "loss.png",
                 "cache/train.npz", "cache/val.npz"):
        assert (out / name).is_file(), name
    h = result.history
    assert h["train_sequences"] == ["a", "b"] and h["val_sequences"] == ["c"]
    assert h["step"] == [2, 4] and len(h["val"]) == 2 and h["best_step"] in (2, 4)
    # the weights load as the tracker's localizer
    weights = concept.load_weights(localizer_path=out / "localizer.npz")
    assert jax.tree.structure(weights.localizer) == jax.tree.structure(localizer.shapes())
    # a longer run with the same settings continues from the checkpoint and the cache
    monkeypatch.setattr(dataset, "build", lambda *a, **k: pytest.fail("samples rebuilt"))
    more = dataclasses.replace(settings, steps=6)
    again = loop.train(data, out, settings=more, config=SMALL, backbone=backbone,
                       progress=False)
    assert again.history["step"] == [2, 4, 6]
    assert json.loads((out / "history.json").read_text())["step"] == [2, 4, 6]


def test_no_sequences(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match=r"training data: .*empty: no sequence found"):
        loop.train(empty, tmp_path / "out")
    code = cli.main(argv=["train-localizer", "--data", str(empty), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("jvtrack train-localizer: error: training data: ")
    assert "empty" in err and len(err.splitlines()) == 1
    code = cli.main(argv=["train-localizer", "--data", str(tmp_path / "missing"), "--out",
                          str(tmp_path / "o")])
    assert code == 2 and "missing: not a folder" in capsys.readouterr().err
