"""A sweep's setting gives exactly the boxes and scores of `jvtrack.track` with that setting, for
every tracker; the grid, the threads and the written table."""

import json
from typing import NamedTuple

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
import pytest

import jvtrack
from jvtrack import evaluation, sequences, sweeps, synthetic
from jvtrack.trackers import color, concept, driver, get_tracker


@pytest.fixture(scope="module")
def seqs():
    """Two tiny sequences of one shape (one compile per tracker), different content."""
    a = synthetic.make_sequence(num_frames=8, height=96, width=128, seed=0)
    b = synthetic.make_sequence(num_frames=8, height=96, width=128, seed=2)
    return [("a", a.frames, a.boxes), ("b", b.frames, b.boxes)]


# three settings each (a batch of three is where a vmapped step's float results moved away from
# the unbatched step's); the concept tracker on its smallest backbone window, to stay quick
CASES = {
    "vote": (None, {"center_floor": [0.3, 0.5, 0.7]}),
    "color": (None, {"count_prior": [0.005, 0.02, 0.05]}),
    "concept": (concept.ConceptConfig(backbone_size=64), {"update_rate": [0.2, 0.5, 0.8]}),
}


@pytest.mark.parametrize("method", sorted(CASES))
def test_sweep_gives_the_boxes_of_track(seqs, method):
    config, grid = CASES[method]
    tracker = get_tracker(method)
    result = sweeps.sweep(seqs, grid, method=method, config=config)
    assert result.names == ("a", "b") and result.method == method
    assert result.settings == tuple({k: v} for k, vs in grid.items() for v in vs)
    assert result.auc.shape == result.precision20.shape == (3, 2)
    for p, setting in enumerate(result.settings):
        params = tracker.default_params(**setting)
        for b, (_, frames, boxes) in enumerate(seqs):
            want = jvtrack.track(frames, boxes[0], method=method, config=config, params=params)
            np.testing.assert_array_equal(result.boxes[p][b], want)
            metrics = evaluation.sequence_metrics(want, boxes)
            assert result.auc[p, b] == float(metrics.auc)
            assert result.precision20[p, b] == float(metrics.precision20)
    # the settings are applied: they move the boxes
    assert any(not np.array_equal(result.boxes[0][b], result.boxes[-1][b]) for b in range(2))


def test_sweep_gives_the_boxes_of_track_on_girl(shared_data):
    """The vote tracker on two 8-frame stretches of Girl, where a vmapped sweep's boxes were not
    track's (from frame 1 on; jvtrack sweep scored Girl 0.491 at the defaults, eval 0.580)."""
    seq = sequences.find_sequences([shared_data("tracking", "Girl")])[0]
    frames, gt = sequences.load_frames(seq), np.asarray(seq.boxes, np.float32)
    parts = [(f"Girl@{lo}", frames[lo:lo + 8], gt[lo:lo + 8]) for lo in (0, 200)]
    grid = {"center_floor": [0.3, 0.5, 0.7]}
    result = sweeps.sweep(parts, grid, method="vote")
    for p, setting in enumerate(result.settings):
        params = get_tracker("vote").default_params(**setting)
        for b, (_, f, boxes) in enumerate(parts):
            want = jvtrack.track(f, boxes[0], method="vote", params=params)
            np.testing.assert_array_equal(result.boxes[p][b], want)


def test_threads_change_nothing(seqs):
    """One run at a time and the default threads give the same boxes (the method given by name
    there, as the Tracker object here)."""
    grid = {"a": [0.3, 0.7]}
    together = sweeps.sweep(seqs, grid, method="color")
    apart = sweeps.sweep(seqs, grid, method=color.TRACKER, workers=1)
    assert apart.method == together.method == "color"
    for p in range(2):
        for b in range(2):
            np.testing.assert_array_equal(apart.boxes[p][b], together.boxes[p][b])
    np.testing.assert_array_equal(apart.auc, together.auc)
    with pytest.raises(ValueError, match="workers must be >= 1"):
        sweeps.sweep(seqs, grid, method="color", workers=0)


def test_param_grid_and_errors(seqs):
    base = get_tracker("vote").default_params()
    each, settings = sweeps.param_grid(
        base, {"theta_u": [0.05, 0.1], "occlusion": [0.2, 0.3, 0.4]}
    )
    assert len(each) == len(settings) == 6 and settings[1] == {"theta_u": 0.05, "occlusion": 0.3}
    assert each[1] == base._replace(theta_u=jnp.float32(0.05), occlusion=jnp.float32(0.3))
    for params, setting in zip(each, settings):
        assert type(params) is type(base)
        for field in base._fields:
            value = getattr(params, field)
            assert value.dtype == jnp.float32 and value.shape == ()
            want = setting.get(field, getattr(base, field))
            assert value == jnp.float32(want), field
    assert sweeps.param_grid(base, {}) == ((base,), ({},))
    with pytest.raises(ValueError, match="unknown parameter 'nope'"):
        sweeps.param_grid(base, {"nope": [1.0]})
    with pytest.raises(ValueError, match="no values"):
        sweeps.param_grid(base, {"theta_u": []})
    with pytest.raises(ValueError, match="no sequences"):
        sweeps.sweep([], {}, method="vote")
    name, frames, boxes = seqs[0]
    with pytest.raises(ValueError, match="sequence 'a'.*do not match"):
        sweeps.sweep([(name, frames, boxes[:-1])], {}, method="color")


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
            np.testing.assert_allclose(result.boxes[p][b], pred, rtol=1e-6)
    assert len(set(result.auc[:, 0])) == 3  # the settings differ


def test_write_sweep(tmp_path, monkeypatch):
    result = sweeps.SweepResult(
        "vote",
        ("a", "b"),
        ({"theta_v": 0.2}, {"theta_v": 0.4}),
        np.array([[0.5, 0.7], [0.6, 0.2]]),
        np.array([[0.9, 1.0], [0.8, 0.3]]),
        ((np.zeros((3, 4), np.float32),) * 2,) * 2,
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
