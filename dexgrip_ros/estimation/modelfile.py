"""Reading a model file without PyTorch: the weights as numpy arrays (run time).

A model file (``.pt``, :func:`dexgrip_ros.estimation.models.save_model`) is
``torch.save`` of a plain dict (``format``, ``meta`` as a JSON string, ``tensors``);
torch's zip format holds that dict as a pickle and each tensor's bytes as a member
of the archive. :func:`read_weights` reads it with a restricted unpickler that knows
exactly four names -- ``torch._utils._rebuild_tensor_v2``, torch's typed storages
(float32/float64), ``collections.OrderedDict`` (the tensors' empty hook table) -- and
refuses any other global, so a pickle that would run code is refused here as
``torch.load(weights_only=True)`` refuses it (it never imports or calls anything
else). The tensors become read-only numpy arrays; shapes, finiteness and the
normalisation are checked here, once, for every reader of a model file
(:func:`~dexgrip_ros.estimation.models.load_model` builds the torch module from these
same arrays).

Why: the estimators' run time is numpy only (``inference._NumpyMLP``), and importing
torch to read six small tensors cost 1.7 s of CPU (several seconds of wall time on a
loaded machine) in every process that estimates: the first closed-loop lift of a
process, estimator_node's start, ``dexgrip lift``.
"""

from __future__ import annotations

import collections
import io
import json
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.errors import UserError

FORMAT = "dexgrip-mlp-v1"
OUTPUTS = ("linear", "logistic")
#: bounds of the hidden layers a file may declare (a file is data, not trusted)
MAX_LAYERS = 4
MAX_WIDTH = 1024
_STORAGES = {"DoubleStorage": np.dtype("<f8"), "FloatStorage": np.dtype("<f4")}


class ModelFileError(UserError):
    """A model file is missing, corrupt, not a model, or does not fit its use."""


def hidden_widths(hidden) -> list[int]:
    """The hidden layers' widths of ``hidden`` (one int, or a list of them); ValueError."""
    widths = [hidden] if isinstance(hidden, int) else list(hidden) \
        if isinstance(hidden, (list, tuple)) else None
    if not widths or len(widths) > MAX_LAYERS or not all(
            isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= MAX_WIDTH
            for w in widths):
        raise ValueError(f"hidden layers must be 1-{MAX_LAYERS} widths of 1-{MAX_WIDTH} "
                         f"units, got {hidden!r:.60}")
    return widths


def layer_tensors(tensors: dict) -> list:
    """(w_i, b_i) of ``tensors`` (named as :func:`tensor_names`), i = 1, 2, ... in order."""
    n = sum(1 for k in tensors if k.startswith("w"))
    return [(tensors[f"w{i}"], tensors[f"b{i}"]) for i in range(1, n + 1)]


def tensor_names(n_layers: int) -> tuple[str, ...]:
    """The tensors of a network of ``n_layers`` hidden layers, in order.

    The normalisation (``x_mean``, ``x_std``), then ``w1, b1 ... w(L+1), b(L+1)`` from the
    input on.
    """
    return ("x_mean", "x_std", *(f"{k}{i}" for i in range(1, n_layers + 2) for k in "wb"))


@dataclass(frozen=True)
class Weights:
    """An MLP's stored arrays (:func:`tensor_names`, float64 or float32) and its output kind."""

    tensors: dict[str, np.ndarray]
    output: str

    @property
    def n_inputs(self) -> int:
        return int(self.tensors["w1"].shape[1])

    def layers(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(weight, bias) of every linear layer, input side first."""
        return layer_tensors(self.tensors)


class _Refused(pickle.UnpicklingError):
    """A global the model format does not have (code, not tensors)."""


@dataclass(frozen=True)
class _Storage:
    dtype: np.dtype


def _rebuild_tensor(storage, offset, size, stride, requires_grad=False, hooks=None,
                    *_metadata) -> np.ndarray:
    if not isinstance(storage, np.ndarray):
        raise pickle.UnpicklingError("tensor without a storage")
    size, stride = tuple(int(s) for s in size), tuple(int(s) for s in stride)
    offset = int(offset)
    need = offset + sum((n - 1) * s for n, s in zip(size, stride, strict=True)) + 1 \
        if all(size) else 0
    if offset < 0 or need > storage.size or any(s < 0 for s in stride):
        raise pickle.UnpicklingError("tensor outside its storage")
    item = storage.itemsize
    view = np.lib.stride_tricks.as_strided(storage[offset:], shape=size,
                                           strides=tuple(s * item for s in stride))
    out = np.array(view, dtype=storage.dtype.newbyteorder("="))
    out.flags.writeable = False
    return out


class _TensorUnpickler(pickle.Unpickler):
    def __init__(self, data: bytes, archive: zipfile.ZipFile, prefix: str) -> None:
        super().__init__(io.BytesIO(data))
        self._archive, self._prefix = archive, prefix

    def find_class(self, module: str, name: str):
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return _rebuild_tensor
        if module == "torch" and name in _STORAGES:
            return _Storage(_STORAGES[name])
        if (module, name) == ("collections", "OrderedDict"):
            return collections.OrderedDict
        raise _Refused(f"GLOBAL {module}.{name} was not an allowed global")

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"
                and isinstance(pid[1], _Storage)):
            raise pickle.UnpicklingError(f"unexpected persistent id {pid!r:.60}")
        _, kind, key, _location, numel = pid
        raw = self._archive.read(f"{self._prefix}/data/{key}")
        if len(raw) < int(numel) * kind.dtype.itemsize:
            raise pickle.UnpicklingError(f"storage {key}: {len(raw)} bytes, short")
        return np.frombuffer(raw, dtype=kind.dtype, count=int(numel))


def _unpickle(path: Path) -> Any:
    with zipfile.ZipFile(path) as archive:
        pkl = [n for n in archive.namelist() if n.endswith("/data.pkl") and n.count("/") == 1]
        if len(pkl) != 1:
            raise pickle.UnpicklingError("not a torch zip archive")
        prefix = pkl[0].split("/", 1)[0]
        order = f"{prefix}/byteorder"
        if order in archive.namelist() and archive.read(order).strip() != b"little":
            raise pickle.UnpicklingError("big-endian tensors")
        return _TensorUnpickler(archive.read(pkl[0]), archive, prefix).load()


def read_weights(path: str | Path) -> tuple[Weights, dict[str, Any]]:
    """A model file's checked weights and metadata; :class:`ModelFileError` (one line) else."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"model file {path}: not found")
    try:
        blob = _unpickle(path)
    except _Refused as exc:
        raise ModelFileError(f"model file {path}: refused, it carries code, not only "
                             f"tensors ({str(exc)[:100]})") from None
    except (pickle.UnpicklingError, EOFError, OSError, ValueError, TypeError, KeyError,
            IndexError, AttributeError, zipfile.BadZipFile, RuntimeError) as exc:
        raise ModelFileError(f"model file {path}: unreadable or corrupt "
                             f"({type(exc).__name__})") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ModelFileError(f"model file {path}: not a {FORMAT} file")
    try:
        meta = json.loads(blob["meta"])
        t = blob["tensors"]
        n_in, output = int(meta["n_inputs"]), meta["output"]
        widths = hidden_widths(meta["hidden"])
        if output not in OUTPUTS:
            raise ValueError(f"output must be one of {OUTPUTS}, got {output!r}")
        shapes = {"x_mean": (n_in,), "x_std": (n_in,)}
        sizes = [n_in, *widths, 1]
        for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True), 1):
            shapes[f"w{i}"], shapes[f"b{i}"] = (b, a), (b,)
        if not isinstance(t, dict) or set(t) != set(shapes):
            raise ValueError(f"tensors: expected {', '.join(shapes)}")
        for k, shp in shapes.items():
            if not isinstance(t[k], np.ndarray) or tuple(t[k].shape) != shp:
                raise ValueError(f"tensor {k}: expected shape {shp}")
            if not np.isfinite(t[k]).all():
                raise ValueError(f"tensor {k}: not finite")
        if not (t["x_std"] > 0).all():
            raise ValueError("tensor x_std: not positive")
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"model file {path}: malformed ({exc})") from None
    return Weights({k: t[k] for k in tensor_names(len(widths))}, output), meta
