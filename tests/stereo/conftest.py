"""Shared stereo fixtures: one simulated scene, one registration, one short tracked sequence
(the pipeline compiles once per test session for 1280 x 720 pairs)."""
import time

import numpy as np
import pytest

from jvtrack.stereo import pipeline, simulate, table


@pytest.fixture(scope="session")
def scene():
    return simulate.default_scene()


@pytest.fixture(scope="session")
def renderer(scene):
    return simulate.Renderer(scene, seed=3)


@pytest.fixture(scope="session")
def registration_pair(renderer):
    """(left, right) registration images of the scene (the table, no scalpel)."""
    return renderer.registration_pair()


@pytest.fixture(scope="session")
def registration(scene, registration_pair):
    return table.register(scene.rig, *registration_pair, layout=scene.layout)


@pytest.fixture(scope="session")
def true_table_left(scene):
    r, t = scene.poses[0]
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r.T, -r.T @ t
    return m


@pytest.fixture(scope="session")
def geom(scene, true_table_left):
    return pipeline.make_geometry(scene.rig, T_table_left=true_table_left,
                                  tip_offset=scene.holder.tip_offset)


@pytest.fixture(scope="session")
def tracked(scene, renderer, geom):
    """24 pairs of the tracing path, the red LED hidden in the left camera at pairs 10-12."""
    rot, tip, _ = simulate.tracing_path(n=240)
    rot, tip = rot[:24], tip[:24]  # the first 0.8 s of the demo's path
    hidden = np.zeros((24, 2, 3), bool)
    hidden[10:13, 0, 0] = True
    truth = simulate.truth(scene, rot, tip, hidden=hidden)
    lefts, rights = renderer.sequence(rot, tip, hidden)
    pose = pipeline.track_sequence(lefts, rights, geom)
    return truth, pose, lefts, rights


@pytest.fixture(scope="session")
def tracked_triangulated(tracked, geom):
    """``tracked``'s pairs without the rigid fit: the LEDs as triangulated one by one."""
    _, _, lefts, rights = tracked
    return pipeline.track_sequence(lefts, rights, geom,
                                   config=pipeline.PipelineConfig(rigid_fit=False))


class FakeCamera:
    """A ``cv2.VideoCapture`` stand-in for camera inputs: ``grab()`` / ``retrieve()`` over
    given BGR frames, failing at the given grab numbers (from 0), each grab taking
    ``grab_s``; ``log`` (a list the cameras may share) logs the calls, ``returned`` the time
    (``time.time()``) each grab returned."""

    def __init__(self, frames, *, fail_grab=(), fail_retrieve=(), log=None, name="",
                 grab_s=0.0):
        self.frames, self.fail_grab, self.fail_retrieve = list(frames), set(fail_grab), \
            set(fail_retrieve)
        self.log = [] if log is None else log
        self.name, self.grabs, self.released, self.grab_s = name, 0, False, grab_s
        self.returned = []

    def grab(self):
        k = self.grabs
        self.grabs += 1
        self.log.append(("grab", self.name, k))
        time.sleep(self.grab_s)
        self.returned.append(time.time())
        return k < len(self.frames) and k not in self.fail_grab

    def retrieve(self):
        k = self.grabs - 1
        self.log.append(("retrieve", self.name, k))
        if k in self.fail_retrieve:
            return False, None
        return True, self.frames[k].copy()

    def release(self):
        self.released = True


@pytest.fixture(scope="session")
def fake_camera():
    """The FakeCamera class."""
    return FakeCamera
