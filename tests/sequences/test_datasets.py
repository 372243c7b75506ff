"""Benchmarks in their published layouts (jvtrack.sequences.datasets): tiny fixture trees of
OTB-100, UAV123, LaSOT, GOT-10k and VOT, each read back with its ground truth and attributes."""
import numpy as np
import pytest

from jvtrack.sequences import UAV123_ATTRIBUTES, SequenceError, find_sequences, load_sequence


def _rows(n, x0=3):
    return "\n".join(f"{x0 + i},5,8,6" for i in range(n)) + "\n"


def test_otb100_targets_ranges_and_attributes(tmp_path, files):
    root = tmp_path / "OTB100"
    files.otb_folder(root, _rows(3).split(), 3, name="Basketball")
    (root / "Basketball" / "attrs.txt").write_text("IV, OCC, DEF\n")
    jogging = root / "Jogging"
    files.write_images(jogging / "img", 4)
    (jogging / "groundtruth_rect.1.txt").write_text(_rows(4))
    (jogging / "groundtruth_rect.2.txt").write_text(_rows(4, x0=10))
    human4 = root / "Human4"
    files.write_images(human4 / "img", 2)
    (human4 / "groundtruth_rect1.txt").write_text("")  # OTB-100 ships this empty file
    (human4 / "groundtruth_rect.2.txt").write_text(_rows(2))
    football1 = root / "Football1"  # 76 images, ground truth of frames 1-74, no cfg.json
    files.write_images(football1 / "img", 76)
    (football1 / "groundtruth_rect.txt").write_text(_rows(74))

    seqs = find_sequences(root)
    assert [s.name for s in seqs] == ["Basketball", "Football1", "Human4", "Jogging-1",
                                      "Jogging-2"]
    by_name = {s.name: s for s in seqs}
    assert by_name["Basketball"].tags == ("IV", "OCC", "DEF")
    assert by_name["Football1"].num_frames == 74
    assert by_name["Football1"].frame_paths[-1].endswith("0074.jpg")
    np.testing.assert_array_equal(by_name["Jogging-1"].boxes[:, 0], [2, 3, 4, 5])  # 1-based
    np.testing.assert_array_equal(by_name["Jogging-2"].boxes[:, 0], [9, 10, 11, 12])
    assert by_name["Jogging-1"].frame_paths == by_name["Jogging-2"].frame_paths
    with pytest.raises(SequenceError, match="2 targets .*find_sequences"):
        load_sequence(jogging)


def _uav_root(tmp_path, files, *, config=True):
    root = tmp_path / "UAV123"
    anno, images = root / "anno" / "UAV123", root / "data_seq" / "UAV123"
    (anno / "att").mkdir(parents=True)
    files.write_images(images / "bike1", 3, digits=6)
    files.write_images(images / "bird1", 8, digits=6)
    (anno / "bike1.txt").write_text("3,5,8,6\n4,5,8,6\nNaN,NaN,NaN,NaN\n")
    (anno / "bird1_1.txt").write_text(_rows(3))
    (anno / "bird1_2.txt").write_text(_rows(2))
    (anno / "att" / "bike1.txt").write_text("1,0,0,1,0,0,0,0,0,0,1,0\n")
    if config:
        (root / "configSeqs.m").write_text(
            "seqUAV123={struct('name','bike1','path','..\\data_seq\\UAV123\\bike1\\',"
            "'startFrame',1,'endFrame',3,'nz',6,'ext','jpg','init_rect',[0,0,0,0]),...\n"
            "struct('name','bird1_1','path','..\\data_seq\\UAV123\\bird1\\','startFrame',1,"
            "'endFrame',3,'nz',6,'ext','jpg','init_rect',[0,0,0,0]),...\n"
            "struct('name','bird1_2','path','..\\data_seq\\UAV123\\bird1\\','startFrame',6,"
            "'endFrame',7,'nz',6,'ext','jpg','init_rect',[0,0,0,0])};\n")
    return root


def test_uav123_subsequences_nan_rows_and_attributes(tmp_path, files):
    root = _uav_root(tmp_path, files)
    seqs = find_sequences(root)
    assert [s.name for s in seqs] == ["bike1", "bird1_1", "bird1_2"]
    bike1, _, bird1_2 = seqs
    assert bike1.tags == ("SV", "FM", "CM") and len(UAV123_ATTRIBUTES) == 12
    assert np.isnan(bike1.boxes[2]).all() and bike1.boxes[0, 0] == 2  # NaN kept, 1-based
    assert [p[-10:] for p in bird1_2.frame_paths] == ["000006.jpg", "000007.jpg"]
    assert [s.name for s in find_sequences(root / "anno" / "UAV123")] == [s.name for s in seqs]


def test_uav123_subsequence_without_config_is_refused(tmp_path, files):
    root = _uav_root(tmp_path, files, config=False)
    with pytest.raises(SequenceError, match="bird1_1.txt: no image folder .*configSeqs.m"):
        find_sequences(root)


def test_lasot_classes_one_based_and_flags(tmp_path, files):
    root = tmp_path / "LaSOT"
    for name in ("airplane-1", "airplane-2", "airplane-10", "bird-1"):
        seq = root / name.split("-")[0] / name
        files.write_images(seq / "img", 3, digits=8)
        (seq / "groundtruth.txt").write_text(_rows(3))
        (seq / "full_occlusion.txt").write_text("0,1,0\n")
        (seq / "out_of_view.txt").write_text("0,0,1\n")
    seqs = find_sequences(root)
    assert [s.name for s in seqs] == ["airplane-1", "airplane-2", "airplane-10", "bird-1"]
    first = seqs[0]
    assert first.tags == ("class:airplane",)
    np.testing.assert_array_equal(first.boxes[:, 0], [2, 3, 4])  # 1-based, as OTB
    np.testing.assert_array_equal(first.frame_tags["full_occlusion"], [0, 1, 0])
    np.testing.assert_array_equal(first.frame_tags["out_of_view"], [0, 0, 1])
    assert [s.name for s in find_sequences(root / "bird")] == ["bird-1"]


def _got10k_sequence(folder, files, n, rows):
    files.write_images(folder, n, digits=8)
    (folder / "groundtruth.txt").write_text(rows)
    (folder / "absence.label").write_text("0\n" * (n - 1) + "1\n")
    (folder / "cover.label").write_text("8\n" * (n - 1) + "0\n")
    (folder / "meta_info.ini").write_text("[METAINFO]\nobject_class: zebra\nmotion_class: walk\n")


def test_got10k_splits_zero_based_and_test_first_box(tmp_path, files):
    root = tmp_path / "GOT-10k"
    for split, name, rows in (("val", "GOT-10k_Val_000001", _rows(3)),
                              ("test", "GOT-10k_Test_000001", "3,5,8,6\n")):
        _got10k_sequence(root / split / name, files, 3, rows)
        (root / split / "list.txt").write_text(name + "\n")
    with pytest.raises(SequenceError, match="GOT-10k root; point at one split"):
        find_sequences(root)
    (val,) = find_sequences(root / "val")
    assert val.name == "GOT-10k_Val_000001" and val.tags == ("class:zebra",)
    np.testing.assert_array_equal(val.boxes[:, 0], [3, 4, 5])  # 0-based
    np.testing.assert_array_equal(val.frame_tags["absence"], [0, 0, 1])
    np.testing.assert_array_equal(val.frame_tags["cover"], [8, 8, 0])
    (test,) = find_sequences(root / "test")
    assert test.num_frames == 3 and np.isnan(test.boxes[1:]).all()
    np.testing.assert_array_equal(test.boxes[0], [3, 5, 8, 6])


def test_vot_list_order_and_short_tag_files(tmp_path, files):
    root = tmp_path / "sequences"
    for name in ("zebra", "ants"):
        files.write_images(root / name / "color", 4, digits=8)
        (root / name / "groundtruth.txt").write_text(_rows(4))
        (root / name / "occlusion.tag").write_text("0\n1\n")  # VOT stops at the last tagged frame
    (root / "list.txt").write_text("zebra\nants\n")
    seqs = find_sequences(root)
    assert [s.name for s in seqs] == ["zebra", "ants"]
    np.testing.assert_array_equal(seqs[0].frame_tags["occlusion"], [0, 1, 0, 0])
    (root / "list.txt").write_text("zebra\nmissing\n")
    with pytest.raises(SequenceError, match="list.txt: 1 listed sequences .*missing"):
        find_sequences(root)


def test_bad_attribute_files_are_named(tmp_path, files):
    root = _uav_root(tmp_path, files)
    (root / "anno" / "UAV123" / "att" / "bike1.txt").write_text("1,0,1\n")
    with pytest.raises(SequenceError, match="att/bike1.txt: expected 12 flags"):
        find_sequences(root)
    folder = tmp_path / "vot"
    files.write_images(folder / "color", 2, digits=8)
    (folder / "groundtruth.txt").write_text(_rows(2))
    (folder / "occlusion.tag").write_text("0\n1\n1\n")
    with pytest.raises(SequenceError, match="occlusion.tag: 3 values for 2 frames"):
        load_sequence(folder)
