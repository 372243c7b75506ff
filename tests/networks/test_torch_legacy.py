"""The legacy torch reader: a file written the way torch writes it, the real weights file, and
files that must be refused with a message naming them."""
import os
import pickle
import sys
import types

import numpy as np
import pytest

from jvtrack.networks import torch_legacy, weights


def _write_legacy(path, tensors, monkeypatch, extra_global=None):
    """Write ``tensors`` ({name: float32 array}) as torch's legacy ``torch.save`` does, with
    stand-in ``torch`` modules so the pickle names the same globals."""
    torch = types.ModuleType("torch")
    utils = types.ModuleType("torch._utils")

    class FloatStorage:
        pass

    def _rebuild_tensor_v2(*args):
        raise AssertionError("never called while writing")

    FloatStorage.__module__, FloatStorage.__qualname__ = "torch", "FloatStorage"
    _rebuild_tensor_v2.__module__ = "torch._utils"
    _rebuild_tensor_v2.__qualname__ = "_rebuild_tensor_v2"
    torch.FloatStorage, utils._rebuild_tensor_v2 = FloatStorage, _rebuild_tensor_v2
    monkeypatch.setitem(sys.modules, "torch", torch)
    monkeypatch.setitem(sys.modules, "torch._utils", utils)

    class Ref:
        def __init__(self, key, size):
            self.key, self.size = key, size

    class Tensor:
        def __init__(self, ref, arr):
            self.ref, self.arr = ref, arr

        def __reduce__(self):
            stride = tuple(s // 4 for s in self.arr.strides)
            return (_rebuild_tensor_v2, (self.ref, 0, self.arr.shape, stride, False, None))

    class Writer(pickle.Pickler):
        def persistent_id(self, obj):
            if isinstance(obj, Ref):
                return ("storage", FloatStorage, obj.key, "cpu", obj.size, None)
            return None

    import collections
    state = collections.OrderedDict()
    keys = []
    for i, (name, arr) in enumerate(tensors.items()):
        arr = np.ascontiguousarray(arr, np.float32)
        state[name] = Tensor(Ref(str(100 + i), arr.size), arr)
        keys.append(str(100 + i))
    if extra_global is not None:
        state["evil"] = extra_global
    with open(path, "wb") as f:
        pickle.dump(torch_legacy.MAGIC, f, protocol=2)
        pickle.dump(torch_legacy.PROTOCOL, f, protocol=2)
        pickle.dump({"little_endian": True}, f, protocol=2)
        Writer(f, protocol=2).dump(state)
        pickle.dump(keys, f, protocol=2)
        for arr in tensors.values():
            f.write(np.int64(arr.size).tobytes())
            f.write(np.ascontiguousarray(arr, "<f4").tobytes())


def test_reads_what_torch_writes(tmp_path, monkeypatch):
    rng = np.random.default_rng(0)
    tensors = {"a.weight": rng.normal(size=(4, 3, 2, 2)), "a.bias": rng.normal(size=(4,)),
               "b": rng.normal(size=(2, 5)).T}  # a transposed (non-contiguous) tensor
    path = tmp_path / "w.pth"
    _write_legacy(path, tensors, monkeypatch)
    monkeypatch.delitem(sys.modules, "torch")
    monkeypatch.delitem(sys.modules, "torch._utils")
    got = torch_legacy.load_state_dict(path)
    assert list(got) == list(tensors)
    for name, arr in tensors.items():
        np.testing.assert_array_equal(got[name], np.asarray(arr, np.float32))


def test_refuses_other_globals(tmp_path, monkeypatch):
    path = tmp_path / "evil.pth"
    _write_legacy(path, {"a": np.zeros(2)}, monkeypatch, extra_global=os.system)
    with pytest.raises(weights.WeightsError, match=r"evil\.pth.*system is not allowed"):
        torch_legacy.load_state_dict(path)


def test_real_file(state_dict):
    assert len(state_dict) == 296
    assert state_dict["_conv_stem.weight"].shape == (32, 3, 3, 3)
    assert state_dict["_fc.weight"].shape == (1000, 1280)
    assert state_dict["_fc.weight"].dtype == np.float32
    assert np.isfinite(state_dict["_blocks.15._project_conv.weight"]).all()


def test_truncated_and_missing(tmp_path):
    data = weights.backbone_file().read_bytes()
    cut = tmp_path / "cut.pth"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(weights.WeightsError, match=r"cut\.pth.*truncated"):
        weights.load_backbone(path=cut)
    with pytest.raises(weights.WeightsError, match=r"nope\.pth: weights file not found"):
        weights.load_backbone(path=tmp_path / "nope.pth")
    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"not a pickle at all")
    with pytest.raises(weights.WeightsError, match=r"junk\.pth"):
        weights.load_backbone(path=junk)


def test_other_architecture(tmp_path, monkeypatch, state_dict):
    other = tmp_path / "other.pth"
    _write_legacy(other, {"conv1.weight": np.zeros((8, 3, 3, 3))}, monkeypatch)
    with pytest.raises(weights.WeightsError, match=r"other\.pth: not EfficientNet-Lite0"):
        weights.load_backbone(path=other)
    wide = dict(state_dict)
    wide["_fc.weight"] = np.zeros((10, 1280), np.float32)
    wide["_fc.bias"] = np.zeros(10, np.float32)
    with pytest.raises(weights.WeightsError, match=r"x\.pth: weights of another architecture"):
        weights.convert(wide, path="x.pth")
