import cv2
import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.kernels import boxes


def test_integer_box_holds_its_pixels_and_center():
    box = np.array([2.0, 1.0, 4.0, 3.0], np.float32)  # pixels x 2..5, y 1..3
    got = np.asarray(jax.jit(boxes.mask, static_argnames="shape")(box, shape=(6, 9)))
    ref = np.zeros((6, 9), bool)
    ref[1:4, 2:6] = True
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_allclose(np.asarray(boxes.center(box)), [3.5, 2.0])  # mean of 2..5, of 1..3
    np.testing.assert_allclose(np.asarray(boxes.from_center(boxes.center(box), box[2:])), box)


def test_mask_matches_numpy_on_fractional_boxes():
    rng = np.random.default_rng(0)
    cy, cx = np.mgrid[0:7, 0:9].astype(np.float32)
    for box in rng.uniform([-2, -2, 0.5, 0.5], [8, 6, 7, 6], (20, 4)).astype(np.float32):
        ref = (
            (cx >= box[0] - 0.5)
            & (cx < box[0] + box[2] - 0.5)
            & (cy >= box[1] - 0.5)
            & (cy < box[1] + box[3] - 0.5)
        )
        np.testing.assert_array_equal(np.asarray(boxes.mask(box, shape=(7, 9))), ref)


def test_scale_keeps_the_center():
    box = jnp.array([10.0, 20.0, 7.0, 4.0])
    for f in (2.0, jnp.array([1.5, 3.0])):
        out = boxes.scale(box, f)
        np.testing.assert_allclose(
            np.asarray(boxes.center(out)), np.asarray(boxes.center(box)), atol=1e-5
        )
        np.testing.assert_allclose(np.asarray(out[2:]), np.asarray(box[2:] * f), atol=1e-5)


def test_window_maps_agree_with_cv2_resize():
    """The window's pixel centers are where cv2.resize samples: resizing an image whose values
    are their own x (y) coordinates returns the sample centers."""
    h, w, oh, ow = 30, 40, 12, 16
    ramp_x = np.tile(np.arange(w, dtype=np.float32), (h, 1))
    ramp_y = np.tile(np.arange(h, dtype=np.float32)[:, None], (1, w))
    whole = boxes.image_box((h, w))
    ys, xs = boxes.sample_centers(whole, out_hw=(oh, ow))
    np.testing.assert_allclose(cv2.resize(ramp_x, (ow, oh))[0], np.asarray(xs), atol=1e-4)
    np.testing.assert_allclose(cv2.resize(ramp_y, (ow, oh))[:, 0], np.asarray(ys), atol=1e-4)
    pts = jnp.array([[0.0, 0.0], [3.0, 5.0]])
    np.testing.assert_allclose(
        np.asarray(boxes.points_to_image(pts, whole, out_hw=(oh, ow))),
        [[xs[0], ys[0]], [xs[3], ys[5]]],
        atol=1e-5,
    )


def test_points_and_boxes_map_the_same_way():
    wbox = jnp.array([10.0, 20.0, 60.0, 30.0])
    out_hw = (90, 120)
    box = jnp.array([25.0, 27.0, 13.0, 9.0])
    win = boxes.to_window(box, wbox, out_hw=out_hw)
    np.testing.assert_allclose(np.asarray(win[2:]), [13 * 2, 9 * 3], atol=1e-5)
    # the center of the mapped box is the mapped center; the window box itself is [0, 0, ow, oh]
    np.testing.assert_allclose(
        np.asarray(boxes.center(win)),
        np.asarray(boxes.points_to_window(boxes.center(box)[None], wbox, out_hw=out_hw)[0]),
        atol=1e-4,
    )
    np.testing.assert_allclose(
        np.asarray(boxes.to_window(wbox, wbox, out_hw=out_hw)), [0, 0, 120, 90]
    )
    np.testing.assert_allclose(
        np.asarray(boxes.to_image(win, wbox, out_hw=out_hw)), np.asarray(box), atol=1e-4
    )
    pts = jnp.array([[0.0, 0.0], [119.0, 89.0], [59.5, 44.5]])
    img = boxes.points_to_image(pts, wbox, out_hw=out_hw)
    np.testing.assert_allclose(np.asarray(img[2]), [10 - 0.5 + 30, 20 - 0.5 + 15], atol=1e-5)
    np.testing.assert_allclose(
        np.asarray(boxes.points_to_window(img, wbox, out_hw=out_hw)), np.asarray(pts), atol=1e-4
    )
