"""Read a state dict saved by torch's legacy (pre-1.6, non-zip) serialization, without torch.

The file is five things back to back: a pickled magic number, a pickled protocol version, a
pickled dict of system info, the pickled object (here an ``OrderedDict`` of tensors, each a
``torch._utils._rebuild_tensor_v2`` call on a persistent storage reference), a pickled list of
storage keys, then for each key in that order an int64 element count and the storage's raw
little-endian bytes. A restricted unpickler resolves only the handful of names such a file may
reference (no other global is ever imported), and numpy views the storages.
"""
from __future__ import annotations

import collections
import pickle
from pathlib import Path

import numpy as np

MAGIC = 0x1950A86A20F9469CFC6C  # torch.serialization.MAGIC_NUMBER
PROTOCOL = 1001

_DTYPES = {
    "FloatStorage": np.float32,
    "DoubleStorage": np.float64,
    "HalfStorage": np.float16,
    "LongStorage": np.int64,
    "IntStorage": np.int32,
    "ShortStorage": np.int16,
    "CharStorage": np.int8,
    "ByteStorage": np.uint8,
    "BoolStorage": np.bool_,
}


class WeightsError(ValueError):
    """A weights file is missing, truncated or not what it should be (the message names it)."""


class _StorageType:
    """Stands in for ``torch.<X>Storage``: only its numpy dtype matters."""

    def __init__(self, name: str):
        self.dtype = np.dtype(_DTYPES[name])


class _TensorRef:
    """A tensor to be built once the storages are read: storage key, offset, shape, strides."""

    def __init__(self, storage, offset, shape, stride):
        self.key, self.offset, self.shape, self.stride = storage, int(offset), tuple(shape), stride


def _rebuild_tensor_v2(storage, offset, shape, stride, requires_grad=False, hooks=None, *rest):
    return _TensorRef(storage, offset, shape, tuple(stride))


class _Unpickler(pickle.Unpickler):
    """Resolves ``collections.OrderedDict``, ``torch._utils._rebuild_tensor_v2`` and the storage
    types; any other global is refused (so a file cannot run code while it is read)."""

    def find_class(self, module, name):
        if module == "collections" and name == "OrderedDict":
            return collections.OrderedDict
        if module == "torch._utils" and name == "_rebuild_tensor_v2":
            return _rebuild_tensor_v2
        if module == "torch" and name in _DTYPES:
            return _StorageType(name)
        raise pickle.UnpicklingError(f"global {module}.{name} is not allowed in a weights file")

    def persistent_load(self, pid):
        # ('storage', storage_type, key, location, size[, view_metadata])
        if not (isinstance(pid, tuple) and pid and pid[0] == "storage"):
            raise pickle.UnpicklingError(f"unknown persistent id {pid!r}")
        return (pid[2], pid[1].dtype)


def load_state_dict(path) -> dict[str, np.ndarray]:
    """A legacy torch state dict as ``{name: float32/int ndarray}`` (C-ordered copies).

    Raises:
      WeightsError: the file is missing, truncated, not a legacy torch file, or holds something
        other than a dict of tensors (the message names the file).
    """
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"{path}: weights file not found")
    try:
        with open(path, "rb") as f:
            return _read(f)
    except (pickle.UnpicklingError, EOFError, ValueError, TypeError, KeyError, AttributeError,
            IndexError) as e:
        raise WeightsError(f"{path}: not a readable legacy torch weights file ({e})") from None


def _read(f) -> dict[str, np.ndarray]:
    if pickle.load(f) != MAGIC:
        raise ValueError("wrong magic number")
    if pickle.load(f) != PROTOCOL:
        raise ValueError("unsupported protocol version")
    _Unpickler(f).load()  # system info (endianness, type sizes)
    obj = _Unpickler(f).load()
    if not isinstance(obj, dict):
        raise ValueError(f"holds a {type(obj).__name__}, not a state dict")
    keys = _Unpickler(f).load()
    dtypes = {}
    for ref in obj.values():
        if not isinstance(ref, _TensorRef):
            raise ValueError("a state dict entry is not a tensor")
        dtypes[ref.key[0]] = ref.key[1]
    storages = {}
    for key in keys:
        count = int(np.frombuffer(_exactly(f, 8), "<i8")[0])
        dtype = np.dtype(dtypes.get(key, np.uint8)).newbyteorder("<")
        storages[key] = np.frombuffer(_exactly(f, count * dtype.itemsize), dtype)
    out = {}
    for name, ref in obj.items():
        data = storages[ref.key[0]]
        size = int(np.prod(ref.shape))
        strides = tuple(s * data.itemsize for s in ref.stride)
        last = ref.offset + sum((n - 1) * s for n, s in zip(ref.shape, ref.stride))
        if size and last >= data.size:
            raise ValueError(f"tensor {name} runs past its storage")
        view = np.lib.stride_tricks.as_strided(data[ref.offset:], ref.shape, strides)
        out[name] = np.array(view, dtype=data.dtype.newbyteorder("="))
    return out


def _exactly(f, n: int) -> bytes:
    data = f.read(n)
    if len(data) != n:
        raise EOFError(f"truncated: wanted {n} bytes, got {len(data)}")
    return data
