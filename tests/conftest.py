"""Shared test fixtures."""
import jax
import pytest


@pytest.fixture
def float64():
    """Run a test with jax's float64 on: calibration and geometry are tested in float64. The
    global default stays float32 for the trackers tested in the same process."""
    with jax.enable_x64(True):
        yield
