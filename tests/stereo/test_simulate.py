"""The simulator: its truth against jvtrack's camera model and (7.7), its rendering, and the
virtual arm."""
import jax
import numpy as np

from jvtrack.calibration import camera, rotation
from jvtrack.stereo import simulate, tip


def test_simulator_truth_and_rendering(scene, renderer):
    rot, tips, _ = simulate.tracing_path(n=240)
    tr = simulate.truth(scene, rot[:2], tips[:2])
    # projections agree with jvtrack's camera model (an independent implementation)
    for c in (0, 1):
        r, t = scene.poses[c]
        with jax.enable_x64(True):
            uv = camera.project(tr.leds[0], np.asarray(rotation.matrix_to_rodrigues(r)), t,
                                scene.rig.intrinsics[c])
        np.testing.assert_allclose(np.asarray(uv), tr.uv[0, c], atol=1e-6)
    # the tip is D along T / |T| from the LED center (7.7)
    np.testing.assert_allclose(tip.tip(tr.leds[0], 90.0), tr.tip[0], atol=1e-4)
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


def test_arm_height_is_the_half_cylinder_and_the_path_lies_on_it():
    arm = simulate.Arm(axis_y=-100.0, radius=20.0, x_start=0.0, x_end=50.0)
    # sqrt(r^2 - d^2): d = 0 -> 20, d = 12 -> 16, d = 20 (the edge) and beyond -> 0
    got = simulate.arm_height([10.0, 10.0, 10.0, 10.0, 10.0], [-100.0, -112.0, -88.0, -120.0,
                                                               -60.0], arm=arm)
    np.testing.assert_allclose(got, [20.0, 16.0, 16.0, 0.0, 0.0])
    np.testing.assert_array_equal(simulate.arm_height([-0.5, 50.5], [-100.0, -100.0], arm=arm),
                                  0.0)  # past the arm's ends
    _, tips, _ = simulate.tracing_path(n=90)
    np.testing.assert_allclose(tips[:, 2], simulate.arm_height(tips[:, 0], tips[:, 1]))
    assert (tips[:, 2] > 0).all()  # the cut line is on the arm, not the table
