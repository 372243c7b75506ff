"""The deep concept tracker (chapter 6): the synthetic sequence, jit == eager, the update rule and
the quality gate, and weights files that must be refused with a message naming them."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jvtrack
from jvtrack import evaluation, synthetic
from jvtrack.networks import class_activation, correlation, localizer, siamese
from jvtrack.networks import weights as weight_files
from jvtrack.trackers import METHODS, concept, driver, get_tracker, trackability

TRACKER = get_tracker("concept")
CFG = concept.DEFAULT
SYNTHETIC_AUC = 0.35  # measured 0.410 (30 frames of make_sequence(), correlation localizer)

# compiled once for the module (per config and shape): params and weights are arguments
JIT_INIT = jax.jit(concept.init, static_argnames="config")
JIT_STEP = jax.jit(concept.step, static_argnames="config")
JIT_TRACKABILITY = jax.jit(concept.trackability, static_argnames="config")
JIT_OBSERVE = jax.jit(concept.observe, static_argnames="config")  # the backbone, not op by op


@pytest.fixture(scope="module")
def weights():
    return concept.load_weights()


@pytest.fixture(scope="module")
def sequence():
    seq = synthetic.make_sequence(num_frames=30)  # 240 x 320
    return seq.frames, seq.boxes


def _run(frames, box, weights, **overrides):
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    out = driver.track_sequence(TRACKER, frames, box, jnp.int32(frames.shape[0]), hw, config=CFG,
                                params=concept.default_params(**overrides), weights=weights)
    return out, np.concatenate([np.asarray(box, np.float32)[None], np.asarray(out.box)])


def test_registered():
    assert "concept" in METHODS and TRACKER.name == "concept"
    assert TRACKER.load_weights is concept.load_weights


def test_synthetic_accuracy(sequence, weights):
    frames, boxes = sequence
    out, pred = _run(frames, boxes[0], weights)
    auc = float(evaluation.sequence_metrics(pred, boxes).auc)
    assert auc > SYNTHETIC_AUC, auc
    assert out.score.shape == (29,) and out.lost.dtype == bool and out.status.dtype == jnp.int32
    # the gate is relative to the first frame's quality q0 (6.3.3)
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    state = JIT_INIT(frames[0], boxes[0], hw, config=CFG, params=concept.default_params(),
                     weights=weights)
    assert float(state.first_quality) == float(state.quality) > 0
    threshold = float(concept.default_params().quality_threshold * state.first_quality)
    np.testing.assert_array_equal(np.asarray(out.lost), np.asarray(out.score) < threshold)
    # the public API gives the same boxes (the driver's scan under jit, the shipped weights)
    np.testing.assert_allclose(jvtrack.track(frames, boxes[0], method="concept"), pred, atol=1e-3)


def test_trackability(sequence, weights):
    frames, boxes = sequence
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    kw = dict(config=CFG, params=concept.default_params(), weights=weights)
    result = JIT_TRACKABILITY(frames[0], boxes[0], hw, **kw)
    state = JIT_INIT(frames[0], boxes[0], hw, **kw)
    assert float(result.score) == pytest.approx(float(state.quality))
    check = jvtrack.api.trackability(frames[0], boxes[0], method="concept")
    assert check.score == pytest.approx(float(result.score), abs=1e-5)  # the API's own jit
    assert check.verdict == trackability.VERDICTS[int(result.verdict)]


def test_quality_gate_keeps_the_box(sequence, weights):
    """Above every reachable quality threshold each frame is lost: box and concept stay (the
    score is at most 1, the threshold times q0 > 0.01 above that)."""
    frames, boxes = sequence
    out, pred = _run(frames[:8], boxes[0], weights, quality_threshold=100.0)
    assert bool(np.asarray(out.lost).all())
    np.testing.assert_array_equal(pred, np.broadcast_to(pred[0], pred.shape))
    open_out, open_pred = _run(frames[:8], boxes[0], weights, quality_threshold=-1.0)
    assert not bool(np.asarray(open_out.lost).any())
    assert np.abs(open_pred - pred).max() > 0.5  # with the gate open, the box moves


def test_concept_update_rule(sequence, weights):
    """(6.7) concept = a old + (1 - a) current: a = 1 keeps the first concept."""
    frames, boxes = sequence
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    def step(s, f, p):
        return JIT_STEP(s, f, hw, config=CFG, params=p, weights=weights)

    params = concept.default_params(quality_threshold=-1.0)
    state = JIT_INIT(frames[0], boxes[0], hw, config=CFG, params=params, weights=weights)
    kept, _ = step(state, frames[1], params._replace(update_rate=jnp.float32(1.0)))
    np.testing.assert_array_equal(kept.concept, state.concept)
    half, out = step(state, frames[1], params)
    win = JIT_OBSERVE(frames[1], concept.window_box(state.box, CFG), hw, weights.backbone, CFG)
    fc = weights.backbone["fc"]["kernel"].T
    current, _ = class_activation.target_concept(win.feats, fc[state.classes],
                                            concept.to_fractions(out.box, concept.window_box(
                                                state.box, CFG)))
    np.testing.assert_allclose(half.concept, 0.5 * state.concept + 0.5 * current, atol=2e-3)


def test_template_update_under_the_gate(sequence, weights):
    """template = r old + (1 - r) cells of the new box, only on frames the gate accepts; r = 1
    (the default) keeps the first frame's template."""
    frames, boxes = sequence
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    def step(s, f, p):
        return JIT_STEP(s, f, hw, config=CFG, params=p, weights=weights)

    params = concept.default_params(template_rate=0.5)
    state = JIT_INIT(frames[0], boxes[0], hw, config=CFG, params=params, weights=weights)
    frozen, _ = step(state, frames[3], concept.default_params(quality_threshold=-1.0))
    np.testing.assert_array_equal(frozen.template, state.template)
    trusted, out = step(state, frames[3], params._replace(quality_threshold=jnp.float32(-1.0)))
    assert not bool(out.lost)
    wbox = concept.window_box(state.box, CFG)
    win = JIT_OBSERVE(frames[3], wbox, hw, weights.backbone, CFG)
    mapped = concept.tower_map(win.mid, weights, CFG)  # the default's maps
    cells = correlation.box_template(mapped, concept.to_fractions(out.box, wbox), (6, 6))
    np.testing.assert_allclose(trusted.template, 0.5 * state.template + 0.5 * cells, atol=2e-3)
    assert np.abs(np.asarray(trusted.template - state.template)).max() > 0.1
    lost, out = step(state, frames[3], params._replace(quality_threshold=jnp.float32(100.0)))
    assert bool(out.lost)
    np.testing.assert_array_equal(lost.template, state.template)


def test_combined_box():
    """Center: the mean of the localizer's and the heat map's mass center; half sides blended
    with the previous box's 0.25 at ``size_rate`` and bounded by ``max_scale_change``."""
    heat = np.zeros((6, 6), np.float32)
    heat[4, 1] = 1.0  # mass center (1.5 / 6, 4.5 / 6)
    rect = np.asarray([0.3, 0.2, 0.9, 0.6], np.float32)  # center (0.6, 0.4), half (0.3, 0.2)
    params = concept.default_params()
    got = np.asarray(concept.combined(rect, heat, params))
    c = 0.5 * (np.asarray([0.6, 0.4]) + np.asarray([1.5, 4.5]) / 6)
    half = 0.5 * 0.25 + 0.5 * np.asarray([0.3, 0.2])
    np.testing.assert_allclose(got, np.concatenate([c - half, c + half]), atol=1e-6)
    tight = concept.default_params(size_rate=0.0, max_scale_change=0.1)
    got = np.asarray(concept.combined(rect, heat, tight))
    np.testing.assert_allclose((got[2:] - got[:2]) / 2, [0.275, 0.225], atol=1e-6)
    kept = np.asarray(concept.combined(rect, heat, concept.default_params(size_rate=1.0)))
    np.testing.assert_allclose((kept[2:] - kept[:2]) / 2, [0.25, 0.25], atol=1e-6)


def test_correlated_box(sequence, weights):
    """Center: the mean of the correlation peak and the heat map's mass center; half sides
    ``0.25 * (b + (1 - b) * s)`` with the correlation's size change s; an unmoved frame (the
    first frame again) keeps its box."""
    frames, boxes = sequence
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    params = concept.default_params()
    state = JIT_INIT(frames[0], boxes[0], hw, config=CFG, params=params, weights=weights)
    win = JIT_OBSERVE(frames[3], concept.window_box(state.box, CFG), hw, weights.backbone, CFG)
    win = win._replace(mid=concept.tower_map(win.mid, weights, CFG))  # the default's maps
    heat = class_activation.heat_map(win.feats, state.concept)
    got = np.asarray(concept.correlated(win, heat, state.template, params, CFG))
    resp = correlation.response(win.mid, state.template)
    c = 0.5 * (np.asarray(correlation.peak(resp, window_influence=params.window_influence))
               + np.asarray(class_activation.mass_center(heat)))
    s = float(correlation.scale_change(win.mid, state.template, resp, step=params.scale_step,
                                       penalty=params.scale_penalty))
    half = 0.25 * (0.5 + 0.5 * s)
    np.testing.assert_allclose(got, np.concatenate([c - half, c + half]), atol=1e-6)
    # the options: five sizes, the size change read from a parabola through their peaks
    five = dataclasses.replace(CFG, scales=5, scale_fit="parabola")
    got = np.asarray(concept.correlated(win, heat, state.template, params, five))
    s = float(correlation.scale_change(win.mid, state.template, resp, step=params.scale_step,
                                       penalty=params.scale_penalty, scales=5, fit="parabola"))
    half = 0.25 * (0.5 + 0.5 * s)
    np.testing.assert_allclose(got, np.concatenate([c - half, c + half]), atol=1e-6)
    for bad in (dict(scales=4), dict(scales=1), dict(scale_fit="mean")):
        with pytest.raises(ValueError, match="scales odd"):
            dataclasses.replace(CFG, **bad)
    first = JIT_OBSERVE(frames[0], concept.window_box(state.box, CFG), hw, weights.backbone,
                        CFG)
    mapped = concept.tower_map(first.mid, weights, CFG)
    resp = correlation.response(mapped, state.template)
    np.testing.assert_allclose(correlation.peak(resp, window_influence=0.0), [0.5, 0.5])
    assert float(correlation.scale_change(mapped, state.template, resp, step=params.scale_step,
                                          penalty=params.scale_penalty)) == 1.0


def test_regression_localizer(sequence, weights):
    """``ConceptConfig(localizer="regression")``: the trained network's box through
    :func:`concept.combined`, its own boxes; an unknown localizer is refused."""
    frames, boxes = sequence
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    cfg = dataclasses.replace(CFG, localizer="regression")
    params = concept.default_params()
    state = concept.init(frames[0], boxes[0], hw, config=cfg, params=params, weights=weights)
    _, out = JIT_STEP(state, frames[1], hw, config=cfg, params=params, weights=weights)
    wbox = concept.window_box(state.box, cfg)
    win = JIT_OBSERVE(frames[1], wbox, hw, weights.backbone, cfg)
    heat = class_activation.heat_map(win.feats, state.concept)
    search = localizer.embed(weights.localizer, concept.localizer_input(win, heat)[None],
                             weights.backbone)
    rect = concept.combined(localizer.regress(weights.localizer, state.target[None], search)[0],
                            heat, params)
    np.testing.assert_allclose(out.box, concept.from_fractions(rect, wbox), atol=1e-2)
    with pytest.raises(ValueError, match="localizer one of"):
        concept.ConceptConfig(localizer="template")


def test_siamese_localizer(sequence, weights):
    """``ConceptConfig(localizer="siamese")``: the correlation path on the maps of the trained
    head (template and search window both through it); with the untrained head (the identity)
    it gives the correlation localizer's boxes, with the shipped head others. The same for
    ``"fused"`` (both maps side by side), whose shipped boxes are neither's."""
    frames, boxes = sequence
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    cfg = dataclasses.replace(CFG, localizer="siamese")
    params = concept.default_params()
    state = concept.init(frames[0], boxes[0], hw, config=cfg, params=params, weights=weights)
    # op by op, as the init above: jitted, the network rounds differently (4.6e-4 here)
    first = concept.observe(frames[0], concept.window_box(state.box, cfg), hw, weights.backbone,
                            cfg)
    np.testing.assert_allclose(
        state.template, correlation.template(siamese.adjust(weights.siamese, first.mid)),
        atol=1e-5)
    _, out = JIT_STEP(state, frames[1], hw, config=cfg, params=params, weights=weights)
    wbox = concept.window_box(state.box, cfg)
    win = JIT_OBSERVE(frames[1], wbox, hw, weights.backbone, cfg)
    heat = class_activation.heat_map(win.feats, state.concept)
    rect = concept.correlated(win._replace(mid=siamese.adjust(weights.siamese, win.mid)), heat,
                              state.template, params, cfg)
    np.testing.assert_allclose(out.box, concept.from_fractions(rect, wbox), atol=1e-2)

    def run(config, w):
        out = driver.track_sequence(TRACKER, frames[:8], boxes[0], jnp.int32(8), hw,
                                    config=config, params=params, weights=w)
        return np.asarray(out.box)

    corr = run(dataclasses.replace(CFG, localizer="correlation"), weights)
    untrained = weights._replace(siamese=siamese.init(jax.random.key(0)))
    np.testing.assert_allclose(run(cfg, untrained), corr, atol=1e-2)
    # "fused": the raw and the adjusted maps side by side; the untrained head's are the
    # correlation's twice over, which correlate as the raw map alone
    fused = dataclasses.replace(CFG, localizer="fused")
    np.testing.assert_allclose(run(fused, untrained), corr, atol=1e-2)
    fused_boxes = run(fused, weights)
    assert not np.allclose(fused_boxes, corr, atol=1e-2)
    assert not np.allclose(fused_boxes, run(cfg, weights), atol=1e-2)
    # the shipped head's template is not the raw map's
    assert not np.allclose(state.template, correlation.template(first.mid), atol=1e-2)


def test_jit_equals_eager(sequence, weights):
    frames, boxes = sequence
    hw = jnp.asarray(frames.shape[1:3], jnp.int32)
    params = concept.default_params(quality_threshold=-1.0)
    kw = dict(config=CFG, params=params, weights=weights)
    jit_state = JIT_INIT(frames[0], boxes[0], hw, **kw)
    jit_next, jit_out = JIT_STEP(jit_state, frames[1], hw, **kw)
    eager_state = concept.init(frames[0], boxes[0], hw, **kw)
    eager_next, eager_out = concept.step(eager_state, frames[1], hw, **kw)
    np.testing.assert_array_equal(eager_state.classes, jit_state.classes)
    np.testing.assert_allclose(eager_state.concept, jit_state.concept, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(eager_out.box, jit_out.box, atol=1e-2)
    np.testing.assert_allclose(eager_out.score, jit_out.score, atol=1e-4)
    np.testing.assert_allclose(eager_next.concept, jit_next.concept, rtol=1e-3, atol=1e-4)


def test_bad_weights_files(tmp_path):
    with pytest.raises(weight_files.WeightsError, match=r"gone\.npz: weights file not found"):
        concept.load_weights(localizer_path=tmp_path / "gone.npz")
    data = concept.LOCALIZER_FILE.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: len(data) // 3])
    with pytest.raises(weight_files.WeightsError, match=r"cut\.npz: not a readable weights file"):
        concept.load_weights(localizer_path=cut)
    other = tmp_path / "other.npz"
    small = jax.tree.map(lambda s: np.zeros(s.shape[:-1] + (3,), np.float32), localizer.shapes())
    weight_files.save_tree(other, small)
    with pytest.raises(weight_files.WeightsError, match=r"other\.npz: weights of another archit"):
        concept.load_weights(localizer_path=other)
    with pytest.raises(weight_files.WeightsError, match=r"none\.pth: weights file not found"):
        concept.load_weights(backbone_path=tmp_path / "none.pth")
