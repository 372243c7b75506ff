"""Shared fixtures of the network tests: the pretrained backbone, read once per session, and
the numpy reference of the normalized cross-correlation."""
import numpy as np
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


def _ncc_parts(search, templ):
    """Numpy reference of :func:`jvtrack.networks.correlation.response`, patch by patch: the
    products ``x0 . t`` (h + 1, w + 1), the patches' energies ``|x0|^2`` (h + 1, w + 1) and
    ``|t|^2`` () (``t`` the zero-mean template (k, kw, C), ``x0`` each zero-padded (k, kw)
    patch of the search map (h, w, C) centered on a cell corner, made zero-mean per channel)."""
    search, templ = np.asarray(search, np.float64), np.asarray(templ, np.float64)
    k, kw = templ.shape[:2]
    h, w, _ = search.shape
    t = templ - templ.mean(axis=(0, 1))
    padded = np.pad(search, ((k // 2, k // 2), (kw // 2, kw // 2), (0, 0)))
    prod, energy = np.zeros((h + 1, w + 1)), np.zeros((h + 1, w + 1))
    for i in range(h + 1):
        for j in range(w + 1):
            x0 = padded[i:i + k, j:j + kw] - padded[i:i + k, j:j + kw].mean(axis=(0, 1))
            prod[i, j], energy[i, j] = (x0 * t).sum(), (x0 * x0).sum()
    return prod, energy, (t * t).sum()


@pytest.fixture(scope="session")
def ncc_parts():
    """The function ``(search, templ) -> (products, patch energies, template energy)``."""
    return _ncc_parts
