"""The development split and the attribute groups of the robustness benchmark
(benchmarks/development_split.py, benchmarks/sequence_groups.py): each rule on small cases that
fail when it is reversed, and the fixed split re-derived from the shared data."""
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from jvtrack import sequences

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))  # the benchmarks import each other by name, as scripts do
import development_split as split  # noqa: E402
import sequence_groups as groups  # noqa: E402

sys.path.remove(str(BENCHMARKS))

BOX = [10.0, 10.0, 30.0, 40.0]
HW = (240, 640)


def _groups(name="Deer", boxes=(BOX,), hw=HW, saturation=100.0):
    return groups.attribute_groups(name, np.array(boxes, np.float64), hw, saturation)


def _frames(*pixels):
    """(T, 2, 2, 3) uint8 frames, each of one RGB color."""
    return np.array([np.full((2, 2, 3), p, np.uint8) for p in pixels])


def test_mean_saturation_is_hsv_s_of_every_step_th_frame():
    # HSV S = 255 (max - min) / max: (255, 221, 221) -> 34, (255, 219, 219) -> 36
    assert groups.mean_saturation(_frames((255, 221, 221))) == pytest.approx(34)
    assert groups.mean_saturation(_frames((255, 219, 219))) == pytest.approx(36)
    step = groups.SATURATION_STEP
    frames = _frames(*[(255, 0, 0)] * (step + 1))  # saturation 255 ...
    frames[0] = frames[step] = (255, 221, 221)  # ... except the frames measured
    assert groups.mean_saturation(frames) == pytest.approx(34)
    assert groups.mean_saturation(np.stack([sequences.gray_frame(f) for f in frames])) == 0
    with pytest.raises(ValueError, match="uint8 RGB"):
        groups.mean_saturation(frames[:0])


def test_each_group_rule_and_its_threshold():
    assert _groups() == set()
    assert "gray" in _groups(saturation=34.9) and "gray" not in _groups(saturation=35.0)
    assert "low resolution" in _groups(hw=(240, 399))
    assert "low resolution" not in _groups(hw=(240, 400))
    assert "small target" in _groups(boxes=[[0, 0, 200, 19.5]])  # the shorter side counts
    assert "small target" not in _groups(boxes=[[0, 0, 20, 200], [0, 0, 5, 5]])  # the first box
    assert "scale change" in _groups(boxes=[BOX, [0, 0, 60, 80]])  # area x4: sqrt 2
    assert "scale change" not in _groups(boxes=[BOX, [0, 0, 59, 80]])
    absent = [BOX, [np.nan] * 4, BOX]
    assert "occlusion" in _groups(boxes=absent) and "occlusion" in _groups("Coke")
    assert "occlusion" not in _groups(boxes=[BOX, BOX, BOX])
    assert "aerial" in _groups("uavdt_S1606") and "aerial" in _groups("dtb70_Surfing06")
    assert "aerial" not in _groups("tld_pedestrian2")  # from high above, but no drone's footage
    assert "people" in _groups("Crossing") and "people" not in _groups("David")  # a face
    assert _groups("Crossing:gray", saturation=0) == {"people", "gray"}  # the original's name
    with pytest.raises(ValueError, match="first ground-truth box must be valid"):
        _groups(boxes=[[np.nan] * 4, BOX])


def test_stratified_split_spreads_every_group():
    labels = {**{f"a{i}": {"occlusion"} for i in range(4)},
              **{f"b{i}": {"people"} for i in range(4)},
              "c0": {"people", "gray"}, "c1": {"gray"}, "d0": set(), "d1": set(), "d2": set()}
    tuning, checking = split.stratified_split(labels)
    assert sorted(tuning + checking) == sorted(labels) and not set(tuning) & set(checking)
    assert abs(len(tuning) - len(checking)) <= 1
    for g in ("occlusion", "people", "gray"):
        counts = [sum(g in labels[n] for n in part) for part in (tuning, checking)]
        assert abs(counts[0] - counts[1]) <= 1, (g, counts)
    # halves by name (the rule reversed: no stratification) would put all of a* in one part
    names = sorted(labels)
    assert {n for n in names[:len(names) // 2] if n.startswith("a")} == {f"a{i}" for i in range(4)}
    with pytest.raises(ValueError, match="not in the order"):
        split.stratified_split({"x": {"colour"}})


def test_fixed_split_is_disjoint_and_covers_the_shared_sequences():
    assert len(split.TUNING) == len(split.CHECKING) == 14
    assert not set(split.TUNING) & set(split.CHECKING)
    assert split.part_of("Girl") == split.part_of("Girl:gray") == "checking"
    assert split.part_of("Biker:gray") == "tuning"
    with pytest.raises(KeyError, match="Bolt"):
        split.part_of("Bolt")


def test_fixed_split_is_the_rule_on_the_shared_data(shared_data):
    found = sequences.find_sequences([shared_data("tracking"), shared_data("train")])
    assert sorted(s.name for s in found) == sorted(split.TUNING + split.CHECKING)
    measured = {}
    for seq in found:
        step = groups.SATURATION_STEP  # decode only the frames the saturation is measured on
        some = sequences.load_frames(seq._replace(frame_paths=seq.frame_paths[::step],
                                                  boxes=seq.boxes[::step]))
        saturation = np.mean([cv2.cvtColor(f, cv2.COLOR_RGB2HSV)[..., 1].mean() for f in some])
        measured[seq.name] = groups.attribute_groups(seq.name, seq.boxes, some.shape[1:3],
                                                     saturation)
    assert split.stratified_split(measured) == (split.TUNING, split.CHECKING)
    for g in groups.GROUPS:
        for part in (split.TUNING, split.CHECKING):
            assert any(g in measured[n] for n in part), (g, part)
