"""Shared fixtures of the network tests: the pretrained backbone, read once per session."""
import pytest

from jvtrack.networks import torch_legacy, weights


@pytest.fixture(scope="session")
def state_dict():
    """The pretrained EfficientNet-Lite0 torch state dict (numpy arrays)."""
    return torch_legacy.load_state_dict(weights.backbone_file())


@pytest.fixture(scope="session")
def backbone(state_dict):
    """Its flax params, batch norm folded."""
    return weights.convert(state_dict)
