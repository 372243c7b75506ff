"""A stateful tracker for one frame at a time: ``init(frame, box)``, then ``update(frame)``.

The loop people write around OpenCV's trackers (``tracker.init(frame, box)``, ``ok, box =
tracker.update(frame)``), on the same compiled step as :func:`jvtrack.track`'s streams
(:func:`jvtrack.trackers.driver.init_state`, then :func:`jvtrack.trackers.driver.track_chunk`
on a chunk of one frame): one compile per frame shape and method settings, none per call, and
the boxes :func:`jvtrack.track` gives for the same frames. The state lives on the object; the
compiled functions hold none, so many trackers of one method share them (one per thread).

Example::

    tracker = jvtrack.Tracker(method="vote")
    tracker.init(frames[0], [x, y, w, h])
    for frame in frames[1:]:
        ok, box = tracker.update(frame)   # box (4,) float32 [x, y, w, h], 0-based px
        print(tracker.score, tracker.lost)

Frames are (H, W, 3) uint8 RGB; frames read by ``cv2.imread`` / ``cv2.VideoCapture`` are BGR:
pass ``bgr=True`` (the channels are reversed on the way in) or ``cv2.cvtColor(frame,
cv2.COLOR_BGR2RGB)``.
"""
from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from numpy.typing import ArrayLike

from jvtrack import api
from jvtrack.trackers import driver


class Tracker:
    """A tracker with ``init(frame, box)`` and ``ok, box = update(frame)`` (module docstring).

    Args:
      method: a name from :data:`jvtrack.trackers.METHODS` or a
        :class:`~jvtrack.trackers.driver.Tracker`, as for :func:`jvtrack.track`.
      config, params, weights: as for :func:`jvtrack.track` (defaults when None; the concept
        tracker's weights are loaded here, once).
      bgr: frames come in OpenCV's BGR channel order (converted to RGB on the way in).

    After ``update``, :attr:`output` holds the frame's full output (the tracker's output
    NamedTuple of numpy values: ``box``, ``score``, ``lost``, ``status`` and the tracker's
    other fields); :attr:`box`, :attr:`score`, :attr:`lost` are its main fields. After
    ``init`` it is the initialization row (the given box, score 1, not lost).
    """

    def __init__(self, method: api.Method = "color", *, config: Any = None, params: Any = None,
                 weights: Any = None, bgr: bool = False):
        self._tracker, self._options = api.tracker_options(method, config, params, weights)
        self._bgr = bool(bgr)
        self._carry = None
        self._shape = None
        self._hw = None
        self.output = None
        self.frames = 0  # frames seen since init, the init frame included

    @property
    def method(self) -> str:
        """The tracking method's name."""
        return self._tracker.name

    @property
    def box(self) -> np.ndarray:
        """(4,) float32 ``[x, y, w, h]`` of the last frame, 0-based px."""
        return self._last().box

    @property
    def score(self) -> float:
        """The last frame's score (the tracker's performance measure; 1 at init)."""
        return float(self._last().score)

    @property
    def lost(self) -> bool:
        """Whether the tracker reported the target lost on the last frame."""
        return bool(self._last().lost)

    def init(self, frame: ArrayLike, box: ArrayLike) -> None:
        """Start (or restart) on ``frame`` (H, W, 3) uint8 with the target ``box`` ``[x, y, w,
        h]`` (0-based px); a ValueError names a bad frame or a box off the frame."""
        frame = self._rgb(frame, "init frame")
        box = api.check_box(box, frame.shape[:2])
        self._shape = frame.shape
        self._hw = jnp.asarray(frame.shape[:2], jnp.int32)
        self._carry = driver.init_state(self._tracker, frame, box, self._hw, **self._options)
        self.output = jax.device_get(self._carry.last)
        self.frames = 1

    def update(self, frame: ArrayLike) -> tuple[bool, np.ndarray]:
        """Track one more frame (H, W, 3) uint8 of init's size.

        Returns ``(ok, box)``: ``ok`` is False when the tracker reports the target lost on this
        frame; ``box`` (4,) float32 ``[x, y, w, h]``, 0-based px (the last estimate when lost).
        Raises RuntimeError before ``init``, ValueError for a frame of another size or type.
        """
        if self._carry is None:
            raise RuntimeError("Tracker.update before Tracker.init: call init(frame, box) first")
        frame = self._rgb(frame, f"frame {self.frames}")
        if frame.shape != self._shape:
            raise ValueError(f"frame {self.frames} is {frame.shape[1]}x{frame.shape[0]}; init's "
                             f"was {self._shape[1]}x{self._shape[0]}: call init again for "
                             "another size")
        self._carry, _ = driver.track_chunk(self._tracker, self._carry, frame[None],
                                            jnp.int32(1), self._hw, **self._options)
        self.output = jax.device_get(self._carry.last)
        self.frames += 1
        return not bool(self.output.lost), self.output.box

    def _last(self):
        if self.output is None:
            raise RuntimeError("the Tracker has no frame yet: call init(frame, box) first")
        return self.output

    def _rgb(self, frame: ArrayLike, what: str) -> np.ndarray:
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[-1] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"{what} must be (H, W, 3) uint8 {'BGR' if self._bgr else 'RGB'}, "
                             f"got {frame.dtype} {frame.shape}")
        return np.ascontiguousarray(frame[..., ::-1]) if self._bgr else frame
