"""A tracker for the got10k toolkit's experiments (``ExperimentOTB``, ``ExperimentGOT10k``,
``ExperimentLaSOT``, ``ExperimentVOT``, ...), on :class:`jvtrack.Tracker`.

got10k calls ``tracker.init(image, box)`` on a sequence's first frame and ``box =
tracker.update(image)`` on every later one (its ``Tracker.track`` loop, which it times per
frame). ``image`` is a PIL image; :meth:`Tracker.track` converts modes other than RGB, but
``ExperimentVOT`` (``read_image=True``) hands over the image as opened, so a grayscale frame
arrives as mode ``"L"``: every image is converted to RGB here (``PIL.Image.convert("RGB")``; a
gray frame becomes three equal channels).

Boxes: got10k passes the ground-truth row as its dataset's file holds it and scores the
returned boxes against those rows, so the boxes given and returned are in the dataset's
convention: 1-based by default (OTB's ``groundtruth_rect.txt``, and the reading of the
trackers written for got10k), ``one_based=False`` for 0-based files. Decision record 40 says
why.

Example::

    from got10k.experiments import ExperimentOTB
    from jvtrack.integrations.got10k import Tracker

    experiment = ExperimentOTB("data/OTB", version=2015)
    experiment.run(Tracker(method="vote"))
    experiment.report(["jvtrack-vote"])
"""
from __future__ import annotations

from typing import Any

import numpy as np

try:
    import got10k.trackers
except ImportError as err:  # the optional extra
    raise ImportError("jvtrack.integrations.got10k needs the got10k toolkit: pip install "
                      "'jvtrack[got10k]'") from err

from jvtrack import api, online

ONE_BASED_OFFSET = np.array([1.0, 1.0, 0.0, 0.0])  # a 1-based [x, y, w, h] minus a 0-based one


class Tracker(got10k.trackers.Tracker):
    """A ``got10k.trackers.Tracker`` that tracks with :class:`jvtrack.Tracker` (module
    docstring).

    Args:
      method: a name from :data:`jvtrack.trackers.METHODS` or a
        :class:`~jvtrack.trackers.driver.Tracker`.
      name: the name got10k files the results under (default ``"jvtrack-<method>"``).
      config, params, weights: as for :func:`jvtrack.track`.
      one_based: the dataset's boxes are 1-based (OTB); False for 0-based ones.

    ``init(image, box)``: ``image`` a PIL image (any mode) or an (H, W, 3) uint8 RGB array,
    ``box`` ``[x, y, w, h]`` px in the dataset's convention. ``update(image)`` returns the box,
    (4,) float64 in the same convention. :attr:`online` is the :class:`jvtrack.Tracker`
    underneath (its ``score`` and ``lost`` describe the last frame).
    """

    def __init__(self, method: api.Method = "color", *, name: str | None = None,
                 config: Any = None, params: Any = None, weights: Any = None,
                 one_based: bool = True):
        self.online = online.Tracker(method, config=config, params=params, weights=weights)
        super().__init__(name=name or f"jvtrack-{self.online.method}", is_deterministic=True)
        self._offset = ONE_BASED_OFFSET if one_based else np.zeros(4)

    def init(self, image, box) -> None:
        """Start on ``image`` with the target ``box`` (class docstring)."""
        self.online.init(rgb_array(image), np.asarray(box, np.float64) - self._offset)

    def update(self, image) -> np.ndarray:
        """The target's box in ``image``: (4,) float64 ``[x, y, w, h]`` (class docstring)."""
        _, box = self.online.update(rgb_array(image))
        return box.astype(np.float64) + self._offset


def rgb_array(image) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a PIL image of any mode (``convert("RGB")``), or an array as it
    is (:class:`jvtrack.Tracker` checks it)."""
    if hasattr(image, "convert") and hasattr(image, "mode"):
        image = image if image.mode == "RGB" else image.convert("RGB")
    return np.asarray(image)


__all__ = ["ONE_BASED_OFFSET", "Tracker", "rgb_array"]
