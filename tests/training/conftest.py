"""Shared fixtures of the training tests: the pretrained backbone and a folder of three small
synthetic sequences."""
import pytest

from jvtrack import synthetic
from jvtrack.networks import weights as weight_files


@pytest.fixture(scope="module")
def backbone():
    return weight_files.load_backbone()


@pytest.fixture
def three_sequences(tmp_path, write_otb):
    """``tmp_path / "data"`` holding synthetic sequences a, b, c (6 frames, 96 x 128)."""
    data = tmp_path / "data"
    for seed, name in enumerate(("a", "b", "c")):
        seq = synthetic.make_sequence(num_frames=6, height=96, width=128, seed=seed)
        write_otb(data, name, seq.frames, seq.boxes)
    return data
