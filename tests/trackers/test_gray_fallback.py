"""The fall-backs where colors cannot be tracked, on hand-made frames: the vote tracker's
intensity and gradient descriptors (:func:`jvtrack.trackers.trackability.prefers_gradients`)
and the color tracker's correlation filter (:mod:`jvtrack.trackers.filter_fallback`); both
set the state's ``gray``.

Gray sequence: a 24 x 24 px target of vertical waves (gray level ``125 + 55 sin(2 pi x / 8)``)
on a background of horizontal waves of the same levels and period, 160 x 160 px, the target
moving 2 px a frame right and down. Target and background have the same intensities in the same
shares, so hue, saturation and value cannot tell them apart: only the gradient orientation
does. The colored frame is a red square on green. The tracker runs chapter 5's observations
alone (``appearance=False``: its correlation filter reads gradients on every input and would
follow the waves whatever the descriptors).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack import evaluation
from jvtrack.trackers import color, driver, trackability, vote

HW = (160, 160)
SIDE, STEP, FRAMES = 24, 2, 24
VOTE = vote.TRACKER._replace(default_config=dataclasses.replace(vote.DEFAULT, appearance=False))
TRACKERS = {"vote": VOTE, "color": color.TRACKER}


def _waves(shape, axis):
    index = np.indices(shape)[axis]
    return np.round(125 + 55 * np.sin(2 * np.pi * index / 8)).astype(np.uint8)


def _gray_sequence():
    """(T, H, W, 3) uint8 frames and (T, 4) float32 boxes of the wavy target."""
    frames, boxes = [], []
    for t in range(FRAMES):
        frame = _waves(HW, 0)
        x = y = 40 + STEP * t
        frame[y:y + SIDE, x:x + SIDE] = _waves((SIDE, SIDE), 1)
        frames.append(np.repeat(frame[..., None], 3, axis=-1))
        boxes.append([x, y, SIDE, SIDE])
    return np.stack(frames), np.asarray(boxes, np.float32)


def _colored_frame():
    frame = np.zeros(HW + (3,), np.uint8)
    frame[...] = (0, 160, 0)
    frame[40:64, 40:64] = (220, 30, 30)
    return frame


def _track(tracker, frames, box, *, gray=None):
    """Boxes over the frames and the first frame's choice; ``gray`` overrides the choice."""
    options = dict(config=tracker.default_config, params=tracker.default_params())
    hw = jnp.asarray(HW, jnp.int32)
    carry = driver.init_state(tracker, frames[0], jnp.asarray(box), hw, **options)
    chosen = bool(carry.state.gray)
    if gray is not None:
        carry = carry._replace(state=carry.state._replace(gray=jnp.bool_(gray)))
    _, outs = driver.track_chunk(tracker, carry, frames[1:], jnp.int32(len(frames) - 1), hw,
                                 **options)
    return np.concatenate([box[None], np.asarray(outs.box)]), chosen


def test_rule_by_hand():
    """Gradients only where color says "cannot be tracked" (score <= 0.2, eq. 4.4) and they
    score higher; reversed comparisons or thresholds fail one of these."""
    cases = {(0.1, 0.5): True, (0.2, 0.3): True, (0.1, 0.05): False, (0.25, 0.9): False,
             (0.6, 0.9): False, (-0.3, -0.1): True}
    for (c, g), want in cases.items():
        assert bool(trackability.prefers_gradients(c, g)) is want, (c, g)


def test_color_filter_takes_over_where_a_gray_frame_cannot_be_tracked():
    """The color tracker's rule: the colors' score at most 0.2 (eq. 4.4) and an achromatic
    window. The gray waves score at most 0.2 and the filter takes over; the red square on
    green scores above and it does not; the same waves tinted red (the colors cannot be
    tracked, but there are colors) keep the color models; with ``filter_fallback=False``
    never."""
    frames, boxes = _gray_sequence()
    tinted = frames[0].copy()
    tinted[..., 1:] //= 3  # red waves: hue 0, saturation 2/3, the same value pattern
    hw = jnp.asarray(HW, jnp.int32)
    params = color.default_params()
    off = dataclasses.replace(color.DEFAULT, filter_fallback=False)
    for frame, low, want in ((frames[0], True, True), (_colored_frame(), False, False),
                             (tinted, True, False)):
        state = color.init(frame, jnp.asarray(boxes[0]), hw, config=color.DEFAULT, params=params)
        assert (float(state.trackability) <= trackability.THRESHOLDS[1]) is low
        assert bool(state.gray) is want
        state = color.init(frame, jnp.asarray(boxes[0]), hw, config=off, params=params)
        assert not bool(state.gray)


@pytest.mark.parametrize("method", sorted(TRACKERS))
def test_gray_frames_choose_gradients_and_colored_ones_do_not(method):
    tracker = TRACKERS[method]
    options = dict(config=tracker.default_config, params=tracker.default_params())
    hw = jnp.asarray(HW, jnp.int32)
    frames, boxes = _gray_sequence()
    gray = driver.init_state(tracker, frames[0], jnp.asarray(boxes[0]), hw, **options)
    colored = driver.init_state(tracker, _colored_frame(), jnp.asarray(boxes[0]), hw, **options)
    assert bool(gray.state.gray) and not bool(colored.state.gray)


@pytest.mark.parametrize("method", sorted(TRACKERS))
def test_gradients_follow_a_gray_target_that_hsv_loses(method):
    """With what it chose (the vote tracker's gradients, the color tracker's filter) the tracker
    follows the target over 46 px (mean overlap of the last 5 frames above 1/2); forced to HSV
    on the same frames it loses it (a 24 px box left behind: every overlap under 0.2)."""
    frames, boxes = _gray_sequence()
    tracked, chosen = _track(TRACKERS[method], frames, boxes[0])
    hsv, _ = _track(TRACKERS[method], frames, boxes[0], gray=False)
    assert chosen
    iou_gray = evaluation.overlap(tracked[-5:], boxes[-5:])
    iou_hsv = evaluation.overlap(hsv[-5:], boxes[-5:])
    assert np.mean(iou_gray) > 0.5, iou_gray
    assert np.max(iou_hsv) < 0.2, iou_hsv


def test_a_batch_steps_without_the_filter_unless_a_first_frame_chose_it():
    """``color.batch_config``: a vmapped batch of colored first frames drops the filter's branch
    (both branches would run under ``vmap``); one gray frame in the batch keeps it."""
    frames, boxes = _gray_sequence()
    hw = jnp.asarray(HW, jnp.int32)
    params = color.default_params()

    def states(*first):
        one = [color.init(f, jnp.asarray(boxes[0]), hw, config=color.DEFAULT, params=params)
               for f in first]
        return jax.tree.map(lambda *x: jnp.stack(x), *one)

    colored = _colored_frame()
    assert not color.batch_config(color.DEFAULT, states(colored, colored)).filter_fallback
    assert color.batch_config(color.DEFAULT, states(colored, frames[0])).filter_fallback
    off = dataclasses.replace(color.DEFAULT, filter_fallback=False)
    assert color.batch_config(off, states(colored, colored)) is off
