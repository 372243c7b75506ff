"""BAL loader and camera model: hand-checked projection (cv2.Rodrigues), real files, bad files."""


import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from jvtrack.calibration.bal import BALFormatError, bal_project, bal_residuals, load_bal

DUBROVNIK = ("bal", "dubrovnik", "dubrovnik-3-7-pre.txt")  # parts of the shared data
LADYBUG = ("bal", "ladybug_49_7776", "problem-49-7776-pre.txt")


@pytest.fixture(scope="module")
def dubrovnik(shared_data):
    return load_bal(shared_data(*DUBROVNIK))


def _hand_residual(camera, point, observed):
    """One observation by hand: cv2.Rodrigues, then the BAL camera model as its authors publish it
    (grail.cs.washington.edu/projects/bal: P = R X + t, p = -P / P.z,
    f (1 + k1 |p|^2 + k2 |p|^4) p)."""
    rotation, _ = cv2.Rodrigues(camera[:3].reshape(3, 1))
    p_cam = rotation @ point + camera[3:6]
    p = -p_cam[:2] / p_cam[2]
    r2 = p @ p
    return camera[6] * (1 + camera[7] * r2 + camera[8] * r2**2) * p - observed


def test_dubrovnik_loads(dubrovnik):
    assert dubrovnik.cameras.shape == (3, 9) and dubrovnik.points.shape == (7, 3)
    assert dubrovnik.obs.shape == (19, 2) and dubrovnik.cam_idx.dtype == np.int32
    # first observation line of the file: "0 0     -3.859900e+02 3.871200e+02"
    assert (dubrovnik.cam_idx[0], dubrovnik.pt_idx[0]) == (0, 0)
    np.testing.assert_array_equal(dubrovnik.obs[0], [-385.99, 387.12])
    # first camera value in the file: -1.6943983532198115e-02; focal 1.4300319432711681e+03
    assert dubrovnik.cameras[0, 0] == -1.6943983532198115e-02
    assert dubrovnik.cameras[0, 6] == 1.4300319432711681e03


def test_residuals_match_hand_check(dubrovnik):
    with jax.enable_x64(True):
        res = np.asarray(jax.jit(bal_residuals)(*dubrovnik))
    assert res.dtype == np.float64
    for m in (0, 7, 18):
        cam, pt = dubrovnik.cam_idx[m], dubrovnik.pt_idx[m]
        hand = _hand_residual(dubrovnik.cameras[cam], dubrovnik.points[pt], dubrovnik.obs[m])
        np.testing.assert_allclose(res[m], hand, rtol=1e-10, atol=1e-9)
    # SOURCE.txt: "Initial RMS is 12.06 px for 3-7" (RMS over the 2M residual components)
    assert np.sqrt(np.mean(res**2)) == pytest.approx(12.06, abs=0.005)


def test_ladybug_initial_cost(shared_data):
    prob = load_bal(shared_data(*LADYBUG))
    assert (len(prob.cameras), len(prob.points), len(prob.obs)) == (49, 7776, 31843)
    with jax.enable_x64(True):
        cost = 0.5 * float(jnp.sum(jax.jit(bal_residuals)(*prob) ** 2))
    # the data's SOURCE.txt: 0.5 SSE ~ 8.5e5, the initial cost SciPy's bundle-adjustment
    # cookbook and Ceres report for this problem
    assert cost == pytest.approx(8.509e5, rel=1e-3)


def test_project_jit_vmap_and_gradients(dubrovnik):
    project = jax.jit(bal_project)
    with jax.enable_x64(True):
        cams = jnp.asarray(dubrovnik.cameras)
        pts = jnp.asarray(dubrovnik.points)
        looped = np.stack(
            [project(cams[c], pts[p]) for c, p in zip(dubrovnik.cam_idx, dubrovnik.pt_idx)]
        )
        np.testing.assert_allclose(
            looped - dubrovnik.obs, jax.jit(bal_residuals)(*dubrovnik), rtol=1e-12
        )
        # camera 1 sees all 7 points: the (7, 3) batch equals the loop
        np.testing.assert_allclose(
            project(cams[1], pts), looped[dubrovnik.cam_idx == 1], rtol=1e-12
        )
        # finite, correct gradients at the zero rotation (the Taylor branch)
        zero_rot = cams[1].at[:3].set(0.0)
        at_point = jax.jit(lambda c: bal_project(c, pts[2]))
        check_grads(at_point, (zero_rot,), order=1, modes=("rev",))
        assert np.all(np.isfinite(jax.jit(jax.jacrev(at_point))(zero_rot)))


GOOD = "1 2 2\n0 0 1.0 2.0\n0 1 3.0 4.0\n" + "\n".join(["0.1"] * 9 + ["1.0"] * 6) + "\n"


def test_good_synthetic_file_parses(tmp_path):
    path = tmp_path / "good.txt"
    path.write_text(GOOD)
    prob = load_bal(path)
    assert prob.cameras.shape == (1, 9) and prob.points.shape == (2, 3)
    np.testing.assert_array_equal(prob.pt_idx, [0, 1])


@pytest.mark.parametrize(
    "text, line, words",
    [
        ("", None, "empty file"),
        ("1 2\n", 1, "three integers"),
        ("1 x 2\n", 1, "three integers"),
        ("0 2 2\n", 1, "positive"),
        ("1 2 3\n0 0 1.0 2.0\n0 1 3.0 4.0\n", None, "announces 3 observations"),
        (GOOD.replace("0 1 3.0 4.0", "0 1 3.0"), 3, "needs 4 values"),
        (GOOD.replace("0 1 3.0 4.0", "0 1 3.0 abc"), 3, "not 'int int float float'"),
        (GOOD.replace("0 1 3.0 4.0", "1 1 3.0 4.0"), 3, "camera index 1 outside [0, 1)"),
        (GOOD.replace("0 1 3.0 4.0", "0 2 3.0 4.0"), 3, "point index 2 outside [0, 2)"),
        (GOOD.replace("0 1 3.0 4.0", "0 1 nan 4.0"), 3, "non-finite"),
        (GOOD.rsplit("1.0\n", 1)[0], None, "expected 15 camera and point values"),
        (GOOD + "7.0\n", 19, "trailing data"),
        (GOOD.replace("0.1\n1.0", "0.1\nbad"), 13, "'bad' is not a number"),
        (GOOD.replace("0.1\n1.0", "0.1\ninf"), 13, "non-finite parameter"),
    ],
)
def test_malformed_files_name_file_and_line(tmp_path, text, line, words):
    path = tmp_path / "problem.txt"
    path.write_text(text)
    with pytest.raises(BALFormatError) as err:
        load_bal(path)
    message = str(err.value)
    assert str(path) in message and words in message
    assert (f"line {line}:" if line is not None else "end of file") in message


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_bal(tmp_path / "absent.txt")
