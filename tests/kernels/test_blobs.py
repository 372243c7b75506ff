"""Blob statistics (kernels.blobs) against cv2.connectedComponentsWithStats and numpy."""
import cv2
import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.kernels import blobs, components


def _image():
    rng = np.random.default_rng(0)
    img = np.zeros((40, 56), np.float32)
    yy, xx = np.mgrid[:40, :56]
    for cy, cx, r in ((10.3, 12.7, 4.0), (25.6, 40.2, 5.5), (30.0, 8.0, 1.2)):
        img += 200 * np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * r * r))
    img += rng.uniform(0, 5, img.shape)
    return img


def test_blob_stats_match_opencv_and_numpy():
    img = _image()
    mask = img >= 50
    labels = components.connected_components(mask)
    color = np.stack([img, img * 0.5, img * 0.25], -1)
    b = blobs.blob_stats(labels, jnp.where(mask, img, 0.0), color, max_blobs=4,
                         min_area=15, max_area=500)
    n, cv_labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), 8)
    big = [k for k in range(1, n) if 15 <= stats[k, cv2.CC_STAT_AREA] <= 500]
    assert int(b.valid.sum()) == len(big) == 2  # the 1.2 px blob is below the size filter
    got = sorted(zip(np.asarray(b.center)[np.asarray(b.valid)].tolist(),
                     np.asarray(b.area)[np.asarray(b.valid)].tolist()))
    want = []
    for k in big:
        m = cv_labels == k
        ys, xs = np.nonzero(m)
        w = img[m]
        want.append(([float((w * xs).sum() / w.sum()), float((w * ys).sum() / w.sum())],
                     int(stats[k, cv2.CC_STAT_AREA])))
    want.sort()
    for (c1, a1), (c2, a2) in zip(got, want):
        np.testing.assert_allclose(c1, c2, atol=1e-3)
        assert a1 == a2
    np.testing.assert_allclose(np.asarray(b.color)[np.asarray(b.valid)][:, 1] * 2,
                               np.asarray(b.color)[np.asarray(b.valid)][:, 0], rtol=1e-5)
    assert not np.asarray(b.touches)[np.asarray(b.valid)].any()


def test_border_and_jit():
    mask = np.zeros((20, 20), bool)
    mask[0:5, 3:8] = True  # touches the top edge
    mask[10:15, 10:15] = True
    labels = components.connected_components(mask)
    w = mask.astype(np.float32)
    args = (labels, w, np.stack([w] * 3, -1))
    f = lambda *a: blobs.blob_stats(*a, max_blobs=3, min_area=1, max_area=100)  # noqa: E731
    b = f(*args)
    assert np.asarray(b.touches)[:2].tolist() == [True, False]
    assert np.asarray(b.valid).tolist() == [True, True, False]
    jb = jax.jit(f)(*args)
    for x, y in zip(b, jb):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y))


def test_main_color_equation_7_2():
    # S_r = r^2 - g b, S_g = g^2 - r b, S_b = b^2 - g r
    c = np.array([[250.0, 160.0, 150.0], [120.0, 255.0, 200.0], [90.0, 140.0, 250.0],
                  [255.0, 255.0, 240.0]])
    s = np.stack([c[:, 0] ** 2 - c[:, 1] * c[:, 2], c[:, 1] ** 2 - c[:, 0] * c[:, 2],
                  c[:, 2] ** 2 - c[:, 1] * c[:, 0]], -1)
    got = np.asarray(blobs.main_color(jnp.asarray(c)))
    np.testing.assert_array_equal(got, np.argmax(s, -1))
    assert got[:3].tolist() == [0, 1, 2]
    # S_r - S_g = (r - g)(r + g + b): (7.2) ranks the channels themselves
    np.testing.assert_array_equal(got, np.argmax(c, -1))
