"""The per-pair pipeline against the simulator's truth, cv2's triangulation, and its failure
reasons."""
import cv2
import numpy as np
import pytest

from jvtrack.stereo import pipeline, reasons, simulate


def test_tracks_against_the_truth(tracked):
    truth, pose, _, _ = tracked
    shown = ~truth.hidden.any(axis=(1, 2))
    assert pose.ok[shown].all()
    uv_err = np.abs(pose.uv[shown] - truth.uv[shown])
    assert uv_err.max() < 0.3, uv_err.max()
    led_err = np.linalg.norm(pose.leds[shown] - truth.leds[shown], axis=-1)
    assert np.sqrt(np.mean(led_err**2)) < 0.3 and led_err.max() < 0.8
    tip_err = np.linalg.norm(pose.tip[shown] - truth.tip[shown], axis=-1)
    assert np.sqrt(np.mean(tip_err**2)) < 0.6


def test_hidden_led_fails_and_windows_are_used(tracked):
    truth, pose, _, _ = tracked
    assert not pose.ok[10:13].any()
    assert (pose.reason[10:13] == reasons.MISSING).all()
    assert np.isnan(pose.tip[10:13]).all()
    # acquisition on the first pair and where the windows failed (hidden, then re-acquired)
    assert pose.acquired[0] and not pose.acquired[1:10].any()
    assert pose.acquired[10:14].all() and not pose.acquired[14:].any()


def test_triangulation_matches_opencv(tracked_triangulated, scene, true_table_left):
    pose = tracked_triangulated
    k_d = [(np.array([[i[0], 0, i[2]], [0, i[1], i[3]], [0, 0, 1.0]]), i[4:])
           for i in scene.rig.intrinsics]
    f = 5
    norm = [cv2.undistortPoints(pose.uv[f, c].reshape(-1, 1, 2).astype(np.float64), *k_d[c],
                                criteria=(cv2.TERM_CRITERIA_COUNT, 50, 0)).reshape(-1, 2)
            for c in (0, 1)]
    p1 = np.hstack([np.eye(3), np.zeros((3, 1))])
    p2 = np.hstack([scene.rig.R, scene.rig.T[:, None]])
    xh = cv2.triangulatePoints(p1, p2, norm[0].T, norm[1].T)
    x_left = (xh[:3] / xh[3]).T
    x_table = x_left @ true_table_left[:3, :3].T + true_table_left[:3, 3]
    np.testing.assert_allclose(pose.leds[f], x_table, atol=0.02)


def test_rigid_fit_is_one_triangle_nearer_the_truth(tracked, tracked_triangulated):
    """The fitted LEDs keep one triangle (their sides the learned ones, which move little),
    where the triangulated ones' sides vary by their errors; they and the tip are nearer the
    truth; the detected centers are the same."""
    truth, fitted, _, _ = tracked
    raw = tracked_triangulated
    shown = ~truth.hidden.any(axis=(1, 2))
    np.testing.assert_array_equal(fitted.ok, raw.ok)
    np.testing.assert_array_equal(fitted.uv[shown], raw.uv[shown])
    sides = [np.linalg.norm(p.leds[shown] - np.roll(p.leds[shown], -1, axis=1), axis=-1)
             for p in (fitted, raw)]
    spread = [np.std(s[5:], axis=0).max() for s in sides]  # once a few pairs are learned
    assert spread[0] < 0.3 * spread[1], spread
    rms = (lambda e: np.sqrt(np.mean(np.sum(e**2, -1))))  # noqa: E731
    led = [rms(p.leds[shown] - truth.leds[shown]) for p in (fitted, raw)]
    tip = [rms(p.tip[shown] - truth.tip[shown]) for p in (fitted, raw)]
    assert led[0] < 0.9 * led[1] and tip[0] < 0.8 * tip[1], (led, tip)


def test_step_matches_the_sequence_run(tracked, geom):
    _, pose, lefts, rights = tracked
    state = pipeline.init_state()
    for i in range(3):
        state, p = pipeline.step_jit(state, lefts[i], rights[i], geom,
                                     config=pipeline.PipelineConfig(),
                                     params=pipeline.default_params())
    np.testing.assert_array_equal(np.asarray(p.leds), pose.leds[2])


def _run(renderer, geom, scene, rotations, tips, holder=None):
    if holder is not None:
        renderer = simulate.Renderer(simulate.Scene(scene.rig, scene.poses, holder), seed=1)
    lefts, rights = renderer.sequence(rotations, tips)
    return pipeline.track_sequence(lefts, rights, geom)


@pytest.fixture(scope="module")
def still():
    rot = simulate.holder_rotation(np.radians(15.0), 0.3, 0.2)
    return np.stack([rot] * 3), np.tile([[250.0, -150.0, 40.0]], (3, 1))


def test_changed_triangle_is_a_geometry_failure(renderer, geom, scene, still):
    rot, tips = still
    pose = _run(renderer, geom, scene, rot[:2], tips[:2])
    assert pose.ok.all()
    moved = scene.holder._replace(leds=scene.holder.leds + [[0.0, 8.0, 0.0], [0, 0, 0],
                                                            [0, 0, 0]])
    r2 = simulate.Renderer(simulate.Scene(scene.rig, scene.poses, moved), seed=1)
    lefts, rights = r2.sequence(rot[:1], tips[:1])
    state = pipeline.init_state()
    l0, r0 = renderer.sequence(rot[:1], tips[:1])
    cfg, prm = pipeline.PipelineConfig(), pipeline.default_params()
    state, p0 = pipeline.step_jit(state, l0[0], r0[0], geom, config=cfg, params=prm)
    state, p1 = pipeline.step_jit(state, lefts[0], rights[0], geom, config=cfg, params=prm)
    assert bool(p0.ok) and not bool(p1.ok) and int(p1.reason) == reasons.GEOMETRY
    # with the check off (a huge tolerance) the same pair is tracked: the rule is what fails it
    loose = pipeline.default_params(side_tol=1e6)
    state = pipeline.init_state()
    state, _ = pipeline.step_jit(state, l0[0], r0[0], geom, config=cfg, params=loose)
    _, p2 = pipeline.step_jit(state, lefts[0], rights[0], geom, config=cfg, params=loose)
    assert bool(p2.ok)


def test_extra_led_is_ambiguous_and_collinear_is_degenerate(renderer, geom, scene, still):
    rot, tips = still
    four = scene.holder._replace(leds=np.vstack([scene.holder.leds, [[0.0, -60.0, 0.0]]]))
    # render a fourth, red LED by drawing the holder twice (the second copy's red lands 60 mm
    # away from the first's, inside max_spread)
    r = simulate.Renderer(simulate.Scene(scene.rig, scene.poses, four._replace(
        leds=four.leds[[3, 1, 2]])), seed=2)
    extra_l, extra_r = r.pair(rot[0], tips[0])
    base_l, base_r = renderer.pair(rot[0], tips[0])
    left = np.maximum(base_l, extra_l)
    right = np.maximum(base_r, extra_r)
    cfg, prm = pipeline.PipelineConfig(), pipeline.default_params()
    _, p = pipeline.step_jit(pipeline.init_state(), left, right, geom, config=cfg, params=prm)
    assert int(p.reason) == reasons.AMBIGUOUS and not bool(p.ok)
    line = scene.holder._replace(leds=np.array([[-30.0, 0, 0], [0.0, 0, 0], [30.0, 0, 0]]))
    r = simulate.Renderer(simulate.Scene(scene.rig, scene.poses, line), seed=2)
    left, right = r.pair(rot[0], tips[0])
    _, p = pipeline.step_jit(pipeline.init_state(), left, right, geom, config=cfg, params=prm)
    assert int(p.reason) == reasons.DEGENERATE


def test_reflections_are_removed_by_the_table_height(renderer, scene, still):
    """A bright, sharp table (mirror images as bright as the LEDs, matched in both cameras)
    is tracked: the mirrored points lie below the table."""
    rot, tips = still
    shiny = simulate.Scene(scene.rig, scene.poses, scene.holder,
                           render=simulate.RenderConfig(reflectance=1.0, reflection_sigma=0.0))
    r = simulate.Renderer(shiny, seed=4)
    left, right = r.pair(rot[0], tips[0])
    cfg, prm = pipeline.PipelineConfig(), pipeline.default_params()
    m = np.eye(4)
    rr, tt = scene.poses[0]
    m[:3, :3], m[:3, 3] = rr.T, -rr.T @ tt
    with_table = pipeline.make_geometry(scene.rig, T_table_left=m, tip_offset=90.0)
    _, p = pipeline.step_jit(pipeline.init_state(), left, right, with_table, config=cfg,
                             params=prm)
    assert bool(p.ok)
    truth = simulate.truth(shiny, rot[:1], tips[:1])
    assert np.linalg.norm(np.asarray(p.tip) - truth.tip[0]) < 1.0


@pytest.mark.parametrize("hidden_led", [None, 0, 1])
def test_mirror_images_are_no_tip_without_a_table(scene, hidden_led):
    """Without a table (no height check), a glossy table's mirror images of the LEDs (same
    colors, same triangle, matched in both cameras) with one LED hidden in one camera used to
    outnumber the LEDs around the median anchor and give an ok tip 258 mm off. The anchor is
    the candidate nearest to the left camera: the pair is tracked when all LEDs are seen and
    fails when one is hidden."""
    rot = simulate.holder_rotation(np.radians(15.0), 0.3, 0.2)
    tip = np.array([250.0, -150.0, 40.0])
    glossy = simulate.Scene(scene.rig, scene.poses, scene.holder,
                            render=simulate.RenderConfig(reflectance=0.6, reflection_sigma=1.0))
    hidden = np.zeros((2, 3), bool)
    if hidden_led is not None:
        hidden[hidden_led, hidden_led] = True
    left, right = simulate.Renderer(glossy, seed=4).pair(rot, tip, hidden)
    no_table = pipeline.make_geometry(scene.rig, tip_offset=90.0)
    _, p = pipeline.step_jit(pipeline.init_state(), left, right, no_table,
                             config=pipeline.PipelineConfig(), params=pipeline.default_params())
    if hidden_led is None:
        r, t = scene.poses[0]
        assert bool(p.ok) and np.linalg.norm(np.asarray(p.tip) - (r @ tip + t)) < 1.0
    else:
        assert not bool(p.ok) and int(p.reason) == reasons.MISSING
