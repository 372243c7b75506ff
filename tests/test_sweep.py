"""Vmapped parameter sweeps give the numbers of the individual runs, for both trackers."""

import json
from typing import NamedTuple

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
import pytest

from jvtrack import evaluation, sweeps, synthetic
from jvtrack.trackers import color, driver, get_tracker


@pytest.fixture(scope="module")
def seqs():
    """Two tiny sequences of different lengths (so the batch is padded)."""
    a = synthetic.make_sequence(num_frames=10, height=96, width=128, seed=0)
    b = synthetic.make_sequence(num_frames=10, height=96, width=128, seed=2)
    return [("a", a.frames, a.boxes), ("b", b.frames[:7], b.boxes[:7])]


def _individual(method, seqs, setting):
    """Each sequence on its own (zero-padded to 10 frames with a valid length: one compile)."""
    tracker = get_tracker(method)
    params = tracker.default_params()._replace(**{k: jnp.float32(v) for k, v in setting.items()})
    aucs = []
    for _, frames, boxes in seqs:
        n = frames.shape[0]
        padded = np.zeros((10,) + frames.shape[1:], np.uint8)
        padded[:n] = frames
        hw = jnp.asarray(frames.shape[1:3], jnp.int32)
        out = driver.track_sequence(
            tracker,
            padded,
            boxes[0],
            jnp.int32(n),
            hw,
            config=tracker.default_config,
            params=params,
        )
        pred = np.concatenate([boxes[:1], np.asarray(out.box)[: n - 1]])
        aucs.append(float(evaluation.sequence_metrics(pred, boxes).auc))
    return aucs


@pytest.mark.parametrize(
    "method,grid",
    [
        ("vote", {"theta_v": [0.2, 0.6], "conf_sigma": [0.1, 0.3]}),
        ("color", {"a": [0.3, 0.7]}),
    ],
)
def test_sweep_matches_individual_runs(seqs, method, grid):
    result = sweeps.sweep(seqs, grid, method=method)
    assert result.names == ("a", "b")
    assert result.auc.shape == (np.prod([len(v) for v in grid.values()]), 2)
    assert [tuple(s) for s in result.settings] == [tuple(grid)] * len(result.settings)
    for p in (0, len(result.settings) - 1):  # first and last setting (the grid's corners)
        np.testing.assert_allclose(
            result.auc[p], _individual(method, seqs, result.settings[p]), atol=1e-6
        )
    assert np.all((result.auc >= 0) & (result.auc <= 1))


def test_groups_in_threads(seqs):
    """One group per sequence, run in two threads: the numbers of the single batch (the method
    given by name there, as the Tracker object here)."""
    grid = {"a": [0.3, 0.7]}
    together = sweeps.sweep(seqs, grid, method="color")
    apart = sweeps.sweep(seqs, grid, method=color.TRACKER, batch_bytes=1, workers=2)
    assert apart.method == together.method == "color"
    np.testing.assert_allclose(apart.auc, together.auc, atol=1e-6)
    with pytest.raises(ValueError, match="workers must be >= 1"):
        sweeps.sweep(seqs, grid, method="color", workers=0)


def test_param_grid_and_errors():
    base = get_tracker("vote").default_params()
    stacked, settings = sweeps.param_grid(
        base, {"theta_u": [0.05, 0.1], "occlusion": [0.2, 0.3, 0.4]}
    )
    assert len(settings) == 6 and settings[1] == {"theta_u": 0.05, "occlusion": 0.3}
    assert stacked.theta_u.shape == (6,) and stacked.theta_v.shape == (6,)
    np.testing.assert_allclose(np.asarray(stacked.occlusion), [0.2, 0.3, 0.4] * 2)
    np.testing.assert_allclose(np.asarray(stacked.theta_v), float(base.theta_v))
    with pytest.raises(ValueError, match="unknown parameter 'nope'"):
        sweeps.param_grid(base, {"nope": [1.0]})
    with pytest.raises(ValueError, match="no values"):
        sweeps.param_grid(base, {"theta_u": []})
    with pytest.raises(ValueError, match="no sequences"):
        sweeps.sweep([], {}, method="vote")


def test_groups_bound_padding():
    groups = sweeps._groups(
        [(500, 96, 128), (140, 240, 320), (120, 240, 360), (74, 288, 352)], 1 << 30
    )
    assert sorted(i for g in groups for i in g) == [0, 1, 2, 3]
    assert [0] in groups  # the long small sequence is not padded to the large frames


class ToyParams(NamedTuple):
    shift: jax.Array


class ToyOut(NamedTuple):
    box: jax.Array
    score: jax.Array
    lost: jax.Array
    status: jax.Array


def _toy_step(box, frame, image_hw, *, config, params, weights):
    box = box + jnp.stack([params.shift * jnp.sum(weights), 0.0, 0.0, 0.0])
    return box, ToyOut(box, jnp.float32(1), jnp.bool_(False), jnp.int32(driver.TRACKED))


TOY = driver.Tracker(
    name="toy",
    init=lambda f, b, hw, **_: b,
    step=_toy_step,
    default_config=None,
    default_params=lambda: ToyParams(jnp.float32(0)),
    load_weights=lambda: jnp.full((5,), 0.5, jnp.float32),
)


def test_weights_are_loaded_once_and_not_swept(seqs):
    """A user's own Tracker object as the method. Three settings and weights of 5 values:
    vmapping the weights with the settings would fail on the sizes; each setting moves the box
    by shift x sum(weights) per frame."""
    result = sweeps.sweep(seqs, {"shift": [0.0, 1.0, 2.0]}, method=TOY)
    assert result.method == "toy" and result.auc.shape == (3, 2)
    for p, shift in enumerate((0.0, 1.0, 2.0)):
        for b, (_, frames, boxes) in enumerate(seqs):
            t = np.arange(len(frames))[:, None]
            pred = boxes[0] + t * np.array([shift * 2.5, 0, 0, 0], np.float32)
            want = float(evaluation.sequence_metrics(pred, boxes).auc)
            assert result.auc[p, b] == pytest.approx(want, abs=1e-6)
    assert len(set(result.auc[:, 0])) == 3  # the settings differ


def test_write_sweep(tmp_path, monkeypatch):
    result = sweeps.SweepResult(
        "vote",
        ("a", "b"),
        ({"theta_v": 0.2}, {"theta_v": 0.4}),
        np.array([[0.5, 0.7], [0.6, 0.2]]),
        np.array([[0.9, 1.0], [0.8, 0.3]]),
    )

    def no_backend_switch(*args, **kwargs):
        raise AssertionError("write_sweep must leave the matplotlib backend alone")

    monkeypatch.setattr(matplotlib, "use", no_backend_switch)
    backend = matplotlib.rcParams["backend"]
    paths = sweeps.write_sweep(result, tmp_path / "out")
    assert matplotlib.rcParams["backend"] == backend
    table = paths["markdown"].read_text()
    assert "| theta_v=0.2 | 0.500 | 0.700 | **0.600** |" in table
    data = json.loads(paths["json"].read_text())
    assert data["mean_auc"] == pytest.approx([0.6, 0.4])
    assert paths["plot"].stat().st_size > 1000


def test_public_sweep_is_the_function():
    import jvtrack

    assert jvtrack.sweep is sweeps.sweep
