"""The attribute groups the robustness benchmark reports (a sequence may be in several).

Each group's rule, on a sequence and its frames (a gray version, ``NAME:gray``, is judged by its
own frames and its original's name and ground truth):

- ``gray``: the mean HSV saturation (cv2's ``COLOR_RGB2HSV``, 0-255) of every
  :data:`SATURATION_STEP`-th frame, from the first, is under :data:`GRAY_SATURATION`: every gray
  version (saturation 0) and the originals with little color;
- ``people``: the target is a person's whole body (walking, skating, riding a bike or a board),
  read from the train README's "target" column and OTB's annotations (:data:`PEOPLE`); faces and
  heads (David, Soccer, Girl, Football1, Biker) are not in it;
- ``low resolution``: the frame is under :data:`LOW_RESOLUTION_WIDTH` px wide;
- ``small target``: the first box's shorter side, ``min(w, h)``, is under :data:`SMALL_SIDE` px;
- ``aerial``: footage of a drone benchmark, DTB70, UAV123 or UAVDT (the name's prefix, as the
  train README names them);
- ``occlusion``: OCC in OTB's attribute lists (Biker, Girl), "occlusion" in the train README's
  attributes (:data:`OCCLUSION`), or a ground truth with rows where the target is absent (NaN);
- ``scale change``: ``sqrt(max / min ground-truth box area) >= 2`` (the train README's "Scale").
"""

from __future__ import annotations

import cv2
import numpy as np

from jvtrack import evaluation
from jvtrack.sequences import original_name

GROUPS = ("gray", "people", "low resolution", "small target", "aerial", "occlusion",
          "scale change")
GRAY_SATURATION = 35.0  # mean HSV saturation (0-255) under which footage counts as gray
SATURATION_STEP = 10  # the saturation is measured on every this-many-th frame
LOW_RESOLUTION_WIDTH = 400  # px
SMALL_SIDE = 20  # px, of the first box's shorter side
SCALE_CHANGE = 2.0  # sqrt(max / min box area)
AERIAL_PREFIXES = ("dtb70_", "uav123_", "uavdt_")
PEOPLE = frozenset({"Couple", "Crossing", "Skating1", "MountainBike", "dtb70_Surfing06",
                    "uav123_wakeboard7", "tld_pedestrian2", "uav123_group3_2", "uav123_group2_2",
                    "uav123_person12_1", "uav123_bike1"})
OCCLUSION = frozenset({"Biker", "Girl", "Coke", "Tiger1", "Soccer", "Skating1", "vot14_car",
                       "uav123_group3_2"})


def mean_saturation(frames) -> float:
    """Mean HSV saturation (0-255) of every :data:`SATURATION_STEP`-th of the (T, H, W, 3) uint8
    RGB frames, from frame 0 (each pixel of those frames weighs the same)."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[3] != 3 or frames.dtype != np.uint8 or not len(frames):
        raise ValueError(f"frames must be (T, H, W, 3) uint8 RGB with T >= 1; got "
                         f"{frames.shape} {frames.dtype}")
    return float(np.mean([cv2.cvtColor(f, cv2.COLOR_RGB2HSV)[..., 1].mean()
                          for f in frames[::SATURATION_STEP]]))


def attribute_groups(name: str, boxes, image_hw, saturation: float) -> set[str]:
    """The groups of :data:`GROUPS` a sequence is in (see the module docstring).

    Args:
      name: the sequence's name (a gray version's ``NAME:gray`` counts as ``NAME``).
      boxes: (T, 4) ground truth ``[x, y, w, h]``, 0-based px, NaN rows where the target is
        absent; the first row valid.
      image_hw: ``(height, width)`` of its frames, px.
      saturation: its :func:`mean_saturation`.
    """
    boxes = np.asarray(boxes, np.float64)
    ok = np.asarray(evaluation.valid_boxes(boxes))
    if not ok[0]:
        raise ValueError(f"{name}: the first ground-truth box must be valid, got "
                         f"{boxes[0].tolist()}")
    area = boxes[ok, 2] * boxes[ok, 3]
    base = original_name(name)
    rules = {
        "gray": saturation < GRAY_SATURATION,
        "people": base in PEOPLE,
        "low resolution": image_hw[1] < LOW_RESOLUTION_WIDTH,
        "small target": min(boxes[0, 2], boxes[0, 3]) < SMALL_SIDE,
        "aerial": base.startswith(AERIAL_PREFIXES),
        "occlusion": base in OCCLUSION or not ok.all(),
        "scale change": np.sqrt(area.max() / area.min()) >= SCALE_CHANGE,
    }
    return {g for g in GROUPS if rules[g]}
