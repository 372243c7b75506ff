"""Registration to the table, smoothing, pivot calibration, the rig file and the simulator."""
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack.calibration import camera
from jvtrack.stereo import pivot, rig, simulate, smoothing, table


def test_registration_recovers_the_true_pose(registration, true_table_left, scene):
    assert registration.left.rms < 0.5 and registration.right.rms < 0.5
    pts = np.array([[0.0, 0.0, 850.0], [150.0, 80.0, 900.0]])  # left-camera points
    err = table.apply(registration.T_table_left, pts) - table.apply(true_table_left, pts)
    assert np.abs(err).max() < 0.3
    assert registration.stereo_rotation_deg < 0.3
    assert registration.calibration == rig.fingerprint(scene.rig)


def test_table_file_round_trip_and_other_calibration(tmp_path, registration, scene):
    path = tmp_path / "table.json"
    table.save(path, registration)
    np.testing.assert_allclose(table.load_transform(path, scene.rig), registration.T_table_left)
    other = scene.rig._replace(T=scene.rig.T * 1.01)
    with pytest.raises(ValueError, match="another calibration"):
        table.load_transform(path, other)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match="not a table registration"):
        table.load_transform(tmp_path / "bad.json", scene.rig)


def test_fiducials_missing():
    with pytest.raises(ValueError, match="not found"):
        table.detect_fiducials(np.full((120, 160, 3), 90, np.uint8))


def test_fit_transform_display_and_arm():
    rng = np.random.default_rng(0)
    src = rng.uniform(-100, 100, (6, 3))
    with jax.enable_x64(True):
        from jvtrack.calibration import rotation
        r = np.asarray(rotation.rodrigues_to_matrix(np.array([0.2, -0.4, 1.1])))
    dst = 0.001 * src @ r.T + [0.3, -0.2, 1.5]  # a display in metres
    fit = table.fit_transform(src, dst, with_scale=True)
    assert abs(fit.scale - 0.001) < 1e-9 and fit.rms < 1e-9
    np.testing.assert_allclose(table.apply(fit.matrix, src), dst, atol=1e-9)
    with pytest.raises(ValueError, match="at least 3"):
        table.fit_transform(src[:2], dst[:2])


def test_moving_mean_is_the_texts_n_plus_one_average():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(40, 3)).astype(np.float32)
    ok = np.ones(40, bool)
    ok[[5, 17, 18]] = False
    got = np.asarray(smoothing.moving_mean(x, ok))
    kept = [i for i in range(40) if ok[i]]
    for i in range(40):
        if not ok[i]:
            assert np.isnan(got[i]).all()
            continue
        prev = [j for j in kept if j <= i][-11:]
        np.testing.assert_allclose(got[i], x[prev].mean(0), atol=1e-5)


def test_delays_of_mean_and_kalman():
    t = np.arange(200) / 30.0
    truth = np.stack([80 * t, 20 * np.sin(t), 0 * t], -1).astype(np.float32)
    noisy = truth + np.random.default_rng(2).normal(0, 0.2, truth.shape).astype(np.float32)
    ok = jnp.ones(200, bool)
    mean = smoothing.moving_mean(noisy, ok)
    assert abs(smoothing.delay(mean, truth) - 5.0) < 0.3  # n / 2 pairs behind
    kal = smoothing.kalman(noisy, ok, smoothing.kalman_params())
    assert smoothing.delay(kal, truth) < 0.5
    resid = np.linalg.norm(np.asarray(kal)[20:] - truth[20:], axis=-1)
    raw = np.linalg.norm(noisy[20:] - truth[20:], axis=-1)
    assert resid.mean() < raw.mean()  # it smooths


def test_kalman_predicts_through_failures():
    x = np.stack([np.arange(30.0), np.zeros(30), np.zeros(30)], -1).astype(np.float32)
    ok = np.ones(30, bool)
    ok[20:25] = False
    out = np.asarray(smoothing.kalman(x, ok, smoothing.kalman_params(r=0.01)))
    assert np.isnan(out[20:25]).all()
    assert abs(out[25, 0] - 25.0) < 0.1  # the velocity carried it across the gap


def test_pivot_recovers_the_tip_in_the_holder_frame(scene):
    rot, tips = simulate.pivot_path(n=40)
    holder = scene.holder
    off = np.array([1.5, -2.0, 0.0])  # a tip off the LED normal: not (7.7)'s (0, 0, D)
    leds = simulate.pose_leds(holder, rot, tips) + (rot @ off)[:, None, :]
    leds = leds + np.random.default_rng(3).normal(0, 0.02, leds.shape)
    cal = pivot.calibrate(jnp.asarray(leds, jnp.float32), jnp.ones(40, bool))
    # tip = center + R p with the holder frame of tip.holder_frame (x towards red)
    assert abs(float(cal.tip_holder[2]) - holder.tip_offset) < 0.1
    np.testing.assert_allclose(np.asarray(cal.pivot), tips[0], atol=0.1)
    assert float(cal.rms) < 0.1


def test_pivot_file(tmp_path):
    cal = pivot.PivotCalibration(jnp.array([0.1, 0.2, 90.0]), jnp.zeros(3), jnp.float32(0.1),
                                 jnp.int32(10))
    pivot.save(tmp_path / "p.json", cal)
    np.testing.assert_allclose(pivot.load(tmp_path / "p.json"), [0.1, 0.2, 90.0], rtol=1e-6)
    (tmp_path / "q.json").write_text('{"rms": 1}')
    with pytest.raises(ValueError, match="not a pivot"):
        pivot.load(tmp_path / "q.json")


def test_rig_file_and_its_geometry(tmp_path):
    r = rig.default_rig()
    left, right, intr = rig.default_rig_geometry()
    built = rig.rig_from_poses(left, right, intr)
    np.testing.assert_allclose(r.R, built.R, atol=1e-12)
    np.testing.assert_allclose(r.T, built.T, atol=1e-9)
    assert abs(np.linalg.norm(r.T) - 300.0) < 1e-6  # the documented 300 mm baseline
    assert r.image_size == (1280, 720)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(rig.rig_to_dict(r)))
    assert rig.fingerprint(rig.load_rig(path)) == rig.fingerprint(r)
    mono = {"rms": 0.3, "K": np.eye(3).tolist(), "dist": [0, 0, 0, 0, 0]}
    path.write_text(json.dumps(mono))
    with pytest.raises(ValueError, match="not a stereo calibration"):
        rig.load_rig(path)
    bad = rig.rig_to_dict(r)
    bad["R"] = (2 * np.eye(3)).tolist()
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="not a rotation"):
        rig.load_rig(path)
    with pytest.raises(FileNotFoundError):
        rig.load_rig(tmp_path / "none.json")


def test_simulator_truth_and_rendering(scene, renderer):
    rot, tips, _ = simulate.tracing_path(n=240)
    tr = simulate.truth(scene, rot[:2], tips[:2])
    # projections agree with jvtrack's camera model (an independent implementation)
    for c in (0, 1):
        r, t = scene.poses[c]
        with jax.enable_x64(True):
            from jvtrack.calibration import rotation
            uv = camera.project(tr.leds[0], np.asarray(rotation.matrix_to_rodrigues(r)), t,
                                scene.rig.intrinsics[c])
        np.testing.assert_allclose(np.asarray(uv), tr.uv[0, c], atol=1e-6)
    # the tip is D along T / |T| from the LED center (7.7)
    from jvtrack.stereo import tip as tip_mod
    np.testing.assert_allclose(tip_mod.tip(tr.leds[0], 90.0), tr.tip[0], atol=1e-4)
    hidden = np.zeros((2, 3), bool)
    hidden[1, 2] = True
    left, right = renderer.pair(rot[0], tips[0], hidden)
    for c, img in enumerate((left, right)):
        for k in range(3):
            u, v = np.round(tr.uv[0, c, k]).astype(int)
            peak = img[v - 2:v + 3, u - 2:u + 3].max()
            assert (peak < 120) if (c == 1 and k == 2) else (peak == 255)
    assert left.dtype == np.uint8 and left.shape == (720, 1280, 3)
    assert 5 < np.median(left) < 40  # a dim table
