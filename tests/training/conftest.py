"""Shared fixtures of the training tests: the pretrained backbone and a folder of three small
synthetic sequences."""
import cv2
import pytest

from jvtrack import synthetic
from jvtrack.networks import weights as weight_files
from jvtrack.sequences import write_boxes


@pytest.fixture(scope="module")
def backbone():
    return weight_files.load_backbone()


@pytest.fixture
def three_sequences(tmp_path):
    """``tmp_path / "data"`` holding synthetic sequences a, b, c (6 frames, 96 x 128)."""
    data = tmp_path / "data"
    for seed, name in enumerate(("a", "b", "c")):
        seq = synthetic.make_sequence(num_frames=6, height=96, width=128, seed=seed)
        (data / name / "img").mkdir(parents=True)
        for i, frame in enumerate(seq.frames):
            cv2.imwrite(str(data / name / "img" / f"{i + 1:04d}.jpg"), frame[:, :, ::-1])
        write_boxes(data / name / "groundtruth_rect.txt", seq.boxes)
    return data
