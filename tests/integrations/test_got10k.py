"""jvtrack.integrations.got10k.Tracker under got10k's own ExperimentOTB: the boxes it records are
jvtrack.track's, and the AUC got10k reports is jvtrack.evaluation's on those boxes; PIL images of
any mode are converted to RGB."""
import json

import jax
import numpy as np
import pytest

got10k = pytest.importorskip("got10k")
from got10k.datasets import OTB  # noqa: E402
from got10k.experiments import ExperimentOTB  # noqa: E402
from PIL import Image  # noqa: E402

import jvtrack  # noqa: E402
from jvtrack import evaluation, synthetic  # noqa: E402
from jvtrack.integrations import got10k as adapter  # noqa: E402

# Two sequences named as OTB-2013's (got10k keeps only its version's names); the others of the
# version are absent, and got10k's download of them is switched off below.
NAMES = ("Basketball", "Bolt")
METHOD = "vote"


@pytest.fixture(scope="module")
def otb_root(tmp_path_factory, write_otb):
    """A tiny OTB-2013 layout: <name>/img/0001.jpg ..., groundtruth_rect.txt 1-based."""
    root = tmp_path_factory.mktemp("OTB")
    for seed, name in enumerate(NAMES):
        seq = synthetic.make_sequence(num_frames=30, height=96, width=128, seed=seed)
        write_otb(root, name, seq.frames, seq.boxes)
    return root


@pytest.fixture(scope="module")
def experiment(otb_root, tmp_path_factory):
    """ExperimentOTB run with the adapter and reported (got10k's result and report files)."""
    out = tmp_path_factory.mktemp("got10k")
    with pytest.MonkeyPatch.context() as patch:  # no download of the absent sequences
        patch.setattr(OTB, "_download", lambda self, root_dir, version: None)
        exp = ExperimentOTB(str(otb_root), version=2013, result_dir=str(out / "results"),
                            report_dir=str(out / "reports"))
    tracker = adapter.Tracker(method=METHOD)
    exp.run(tracker)
    performance = exp.report([tracker.name])
    return exp, tracker.name, performance


def _decoded(img_files):
    """The frames as got10k hands them to the tracker (PIL decoding), (T, H, W, 3) uint8."""
    return np.stack([np.asarray(Image.open(f).convert("RGB")) for f in img_files])


def test_recorded_boxes_are_those_of_track(experiment):
    exp, name, _ = experiment
    assert exp.dataset.seq_names == list(NAMES)
    for s, (img_files, anno) in enumerate(exp.dataset):
        recorded = np.loadtxt(f"{exp.result_dir}/{name}/{exp.dataset.seq_names[s]}.txt",
                              delimiter=",")
        expected = jvtrack.track(_decoded(img_files), anno[0] - adapter.ONE_BASED_OFFSET,
                                 method=METHOD)
        # got10k writes '%.3f'; its boxes are 1-based like its ground truth
        np.testing.assert_allclose(recorded, expected + adapter.ONE_BASED_OFFSET, atol=5e-4,
                                   rtol=0)
        assert np.abs(recorded[1:] - anno[1:]).max() > 0.5  # a real track, not the truth


def test_reported_auc_is_jvtrack_evaluations(experiment):
    """Like with like: got10k's success thresholds are np.linspace(0, 1, 21), ours k / 20; they
    differ by an ulp at some k, so first no IoU may lie between the two grids (then both count the
    same frames); both sides score got10k's recorded boxes (row 0 set to the ground truth) in
    float64, and the curves are averaged per sequence on both sides."""
    exp, name, performance = experiment
    grid = np.linspace(0, 1, exp.nbins_iou)
    assert grid.shape == evaluation.SUCCESS_THRESHOLDS.shape
    ours = []
    with jax.enable_x64(True):
        for s, (_, anno) in enumerate(exp.dataset):
            seq_name = exp.dataset.seq_names[s]
            boxes = np.loadtxt(f"{exp.result_dir}/{name}/{seq_name}.txt", delimiter=",")
            iou = np.asarray(evaluation.overlap(boxes, anno))[1:]
            lo = np.minimum(grid, evaluation.SUCCESS_THRESHOLDS)
            hi = np.maximum(grid, evaluation.SUCCESS_THRESHOLDS)
            assert not ((iou[:, None] > lo) & (iou[:, None] <= hi)).any()
            metrics = evaluation.sequence_metrics(boxes, anno)
            theirs = performance[name]["seq_wise"][seq_name]
            np.testing.assert_allclose(metrics.success, theirs["success_curve"], rtol=0,
                                       atol=1e-12)
            assert float(metrics.auc) == pytest.approx(theirs["success_score"], abs=1e-12)
            assert float(metrics.precision20) == pytest.approx(theirs["precision_score"],
                                                               abs=1e-12)
            ours.append(metrics)
        mean = evaluation.mean_metrics(ours)
    overall = performance[name]["overall"]
    assert float(mean.auc) == pytest.approx(overall["success_score"], abs=1e-12)
    assert 0.05 < overall["success_score"] < 0.95  # a curve that can tell the two apart
    with open(f"{exp.report_dir}/{name}/performance.json") as f:  # what got10k wrote
        assert json.load(f)[name]["overall"]["success_score"] == overall["success_score"]


def test_gray_and_palette_images_are_converted():
    seq = synthetic.make_sequence(num_frames=6, height=96, width=128, seed=2)
    gray = [Image.fromarray(f).convert("L") for f in seq.frames]
    as_rgb = [np.asarray(g.convert("RGB")) for g in gray]
    tracker = adapter.Tracker(method="color", one_based=False)
    tracker.init(gray[0], seq.boxes[0])
    got = [tracker.update(g) for g in gray[1:]]
    expected = jvtrack.track(np.stack(as_rgb), seq.boxes[0], method="color")
    np.testing.assert_array_equal(np.stack(got), expected[1:])
    assert adapter.rgb_array(gray[0].convert("P")).shape == (96, 128, 3)


def test_one_based_boxes_are_shifted_both_ways():
    seq = synthetic.make_sequence(num_frames=4, height=96, width=128, seed=2)
    images = [Image.fromarray(f) for f in seq.frames]
    zero, one = adapter.Tracker(method="color", one_based=False), adapter.Tracker(method="color")
    zero.init(images[0], seq.boxes[0])
    one.init(images[0], seq.boxes[0] + adapter.ONE_BASED_OFFSET)
    for image in images[1:]:
        np.testing.assert_array_equal(one.update(image),
                                      zero.update(image) + adapter.ONE_BASED_OFFSET)
    assert one.name == "jvtrack-color"
    assert isinstance(one, got10k.trackers.Tracker)
