"""A TraX server for the VOT toolkit: rectangle regions on image-path frames.

The VOT toolkit starts a tracker as a process and speaks the TraX protocol with it on the
process's standard input and output (vot-trax's ``trax.Server`` over libtrax): ``initialize``
with the first frame's image path and the target region, then ``frame`` with each later path;
each is answered with the target's rectangle. :func:`serve` answers them with
:class:`jvtrack.Tracker` (one compile per frame size, the boxes :func:`jvtrack.track` gives for
the same frames), reading each path with :func:`jvtrack.sequences.decoding.read_image` (RGB).

Regions: VOT's coordinates are 0-based (decision record 08), as jvtrack's, so rectangles pass
unchanged: ``[x, y, w, h]`` px. The server offers the ``rectangle`` format only, so the client
converts a polygon to its bounding rectangle before sending it. Each reply carries the frame's
score as the ``confidence`` property (1 at initialization). A session's problem (an image that
cannot be read, a box off the frame, a frame of another size) ends the session with the
problem as TraX's quit reason, which the toolkit shows, and :func:`serve` raises it.
"""
from __future__ import annotations

from typing import Any

import numpy as np

try:
    import trax
except ImportError as err:  # the optional extra
    raise ImportError("jvtrack trax needs vot-trax: pip install 'jvtrack[vot]'") from err

from jvtrack import api, online
from jvtrack.sequences.decoding import read_image


def serve(*, method: api.Method = "color", config: Any = None, params: Any = None,
          weights: Any = None, name: str | None = None) -> int:
    """Serve TraX requests on stdin/stdout until the client quits; returns the frames tracked.

    Args:
      method, config, params, weights: as for :func:`jvtrack.track`.
      name: the tracker name the server announces (default ``"jvtrack-<method>"``).
    Raises:
      ValueError or OSError: the problem that ended the session (also sent as the quit
        reason).
    """
    tracker = online.Tracker(method, config=config, params=params, weights=weights)
    server = trax.Server([trax.Region.RECTANGLE], [trax.Image.PATH],
                         tracker_name=name or f"jvtrack-{tracker.method}",
                         tracker_family="jvtrack")
    try:
        frames = _answer(server, tracker)
    except (ValueError, OSError, RuntimeError) as problem:
        server.quit(reason=str(problem))
        raise ValueError(str(problem)) from None
    except trax.TraxException as lost:
        raise OSError(f"TraX connection: {lost}") from None
    server.quit()
    return frames


def _answer(server, tracker: online.Tracker) -> int:
    """Answer ``initialize`` and ``frame`` requests until ``quit``; the frames tracked."""
    frames = 0
    while True:
        request = server.wait()
        if request.type == trax.TraxStatus.QUIT:
            return frames
        frame = read_image(request.image[trax.ImageChannel.COLOR].path())
        if request.type == trax.TraxStatus.INITIALIZE:
            box = region_box(request.objects[0][0])
            tracker.init(frame, box)
        else:
            _, box = tracker.update(frame)
        frames += 1
        server.status([(trax.Rectangle.create(*(float(v) for v in box)),
                        {"confidence": f"{tracker.score:.6g}"})])


def region_box(region) -> np.ndarray:
    """(4,) float64 ``[x, y, w, h]`` of a TraX rectangle (or of a polygon's bounds)."""
    if isinstance(region, trax.Rectangle):
        return np.asarray(region.bounds(), np.float64)
    if isinstance(region, trax.Polygon):
        points = np.asarray(list(region), np.float64)
        lo, hi = points.min(axis=0), points.max(axis=0)
        return np.concatenate([lo, hi - lo])
    raise ValueError(f"TraX region of type {region.type}: jvtrack takes rectangles")


__all__ = ["region_box", "serve"]
