"""The stereo pipeline's epipolar check and blob size filter (dissertation 7.3.2) against
same-color reflections: no reflection may become an ok tip.

Frames: the simulator's pair of one holder pose (its mirror images in the table included),
plus a spurious red spot next to the red LED, rendered by the simulator as one more light:

- a *glare*: the red LED's reflection on something shiny near it (LED-sized, dimmer), seen by
  the left camera only, as specular reflections are: its left pixel lies off the epipolar line
  of the right camera's red LED, so only the epipolar check rejects a match with it;
- a *glint*: a pin-point red light (0.4 mm, no glow) seen by both cameras at a consistent 3D
  point: it passes the epipolar check, and its blob is smaller than ``min_area``, so only the
  size filter rejects it.

Each spot is tried with the red LED visible (the pair is tracked, the spot ignored) and hidden
in the left camera (the pair fails: the spot is the only red candidate there). Each case runs
from a fresh state (acquisition on the whole frame, no learned triangle), so that the rule
alone decides it; with the rule switched off by its parameter the same frames give a wrong ok
tip or an ambiguous pair, so the rule is what decides.
"""
import numpy as np
import pytest

from jvtrack.cli.stereo_demo import WRONG_TIP_MM
from jvtrack.stereo import pipeline, reasons, simulate

ROTATION = simulate.holder_rotation(np.radians(15.0), 0.3, 0.2)
TIP = np.array([250.0, -150.0, 40.0])
OFFSET = np.array([0.0, 20.0, 0.0])  # the spot, from the red LED in the holder frame, mm
RED_HIDDEN_LEFT = np.array([[True, False, False], [False, False, False]])
CONFIG = pipeline.PipelineConfig()
# the spot's light: (LED radius mm, gain DN, glow, cameras that see it)
SPOTS = {"glare": (2.5, 540.0, 0.35, (0,)), "glint": (0.4, 900.0, 0.0, (0, 1))}
RULE_OFF = {"glare": {"epipolar_tol": 1e9}, "glint": {"min_area": 0.0, "max_area": 1e9}}


def _spot(scene, name):
    """(left, right) images of the spurious red light alone on the table (cameras that do not
    see it get None)."""
    radius, gain, glow, cameras = SPOTS[name]
    leds = scene.holder.leds.copy()
    leds[0] += OFFSET
    light = simulate.Scene(scene.rig, scene.poses,
                           scene.holder._replace(leds=leds, led_radius=radius),
                           render=simulate.RenderConfig(reflectance=0.0, led_gain=gain,
                                                        glow=glow))
    only_red = np.array([[False, True, True], [False, True, True]])
    pair = simulate.Renderer(light, seed=5).pair(ROTATION, TIP, only_red)
    return tuple(img if c in cameras else None for c, img in enumerate(pair))


@pytest.fixture(scope="module")
def frames(scene):
    """{(spot, red hidden in the left camera): (left, right)}: the holder's pair with the spot
    added (the brighter of the two images per pixel)."""
    renderer = simulate.Renderer(scene, seed=4)
    base = {False: renderer.pair(ROTATION, TIP), True: renderer.pair(ROTATION, TIP,
                                                                      RED_HIDDEN_LEFT)}
    out = {}
    for name in SPOTS:
        spot = _spot(scene, name)
        for hidden, pair in base.items():
            out[name, hidden] = tuple(img if s is None else np.maximum(img, s)
                                      for img, s in zip(pair, spot))
    return out


@pytest.fixture(scope="module")
def true_tip(scene):
    return simulate.truth(scene, ROTATION[None], TIP[None]).tip[0]


def _track(pair, geom, **params):
    _, pose = pipeline.step_jit(pipeline.init_state(), *pair, geom, config=CONFIG,
                                params=pipeline.default_params(**params))
    return pose


@pytest.mark.parametrize("name", sorted(SPOTS))
def test_no_reflection_becomes_an_ok_tip(frames, geom, true_tip, name):
    seen = _track(frames[name, False], geom)
    assert bool(seen.ok), reasons.name(int(seen.reason))
    assert np.linalg.norm(np.asarray(seen.tip) - true_tip) < 1.0
    hidden = _track(frames[name, True], geom)
    assert not bool(hidden.ok) and int(hidden.reason) == reasons.MISSING
    assert np.isnan(np.asarray(hidden.tip)).all()


@pytest.mark.parametrize("name", sorted(SPOTS))
def test_without_the_rule_the_reflection_is_taken(frames, geom, true_tip, name):
    """The same frames with the spot's rule off: the spot is matched as the red LED."""
    seen = _track(frames[name, False], geom, **RULE_OFF[name])
    assert int(seen.reason) == reasons.AMBIGUOUS  # two red LEDs
    hidden = _track(frames[name, True], geom, **RULE_OFF[name])
    assert bool(hidden.ok)  # the spot is the red LED: a wrong tip reported ok
    assert np.linalg.norm(np.asarray(hidden.tip) - true_tip) > WRONG_TIP_MM
