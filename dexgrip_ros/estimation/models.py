"""The thesis's estimator network and its file format (tensors only, never code).

:class:`MLP`: inputs normalised by the training set's mean and standard
deviation (stored with the weights), one hidden layer of tanh units (3 in the
thesis, §5.2/§5.3), one output: linear for mu, logistic for the slipping share.

A model file (``.pt``) is written by :func:`save_model` with ``torch.save`` of a
plain dict — ``format``, ``meta`` (a JSON string) and ``tensors`` (name ->
tensor) — and read by :func:`load_model` with ``torch.load(weights_only=True)``,
which refuses any pickle that would run code. Its metadata says what the inputs
are (task, protocol, feature parameters); :func:`check_inputs` refuses data of
another shape or made with other feature parameters.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dexgrip_ros.errors import UserError

FORMAT = "dexgrip-mlp-v1"
OUTPUTS = ("linear", "logistic")
_TENSORS = ("x_mean", "x_std", "w1", "b1", "w2", "b2")


class ModelFileError(UserError):
    """A model file is missing, corrupt, not a model, or does not fit its use."""


class MLP(torch.nn.Module):
    """Normalise -> Linear(n_in, hidden) -> tanh -> Linear(hidden, 1) -> output."""

    def __init__(self, n_inputs: int, hidden: int = 3, output: str = "linear",
                 x_mean: np.ndarray | None = None, x_std: np.ndarray | None = None,
                 dtype: torch.dtype = torch.float64) -> None:
        super().__init__()
        if output not in OUTPUTS:
            raise ValueError(f"output must be one of {OUTPUTS}, got {output!r}")
        self.output = output
        self.hidden = torch.nn.Linear(n_inputs, hidden, dtype=dtype)
        self.out = torch.nn.Linear(hidden, 1, dtype=dtype)
        mean = np.zeros(n_inputs) if x_mean is None else x_mean
        std = np.ones(n_inputs) if x_std is None else x_std
        self.register_buffer("x_mean", torch.as_tensor(np.asarray(mean), dtype=dtype))
        self.register_buffer("x_std", torch.as_tensor(np.asarray(std), dtype=dtype))

    @property
    def n_inputs(self) -> int:
        return int(self.hidden.in_features)

    def pre(self, x: torch.Tensor) -> torch.Tensor:
        """The output layer's input (before the logistic, for a logistic model)."""
        h = torch.tanh(self.hidden((x - self.x_mean) / self.x_std))
        return self.out(h).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = self.pre(x)
        return torch.sigmoid(z) if self.output == "logistic" else z

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Outputs for the rows of ``X`` (numpy in, numpy out)."""
        with torch.no_grad():
            x = torch.as_tensor(np.asarray(X), dtype=self.x_mean.dtype)
            return self(x).numpy()

    def tensors(self) -> dict[str, torch.Tensor]:
        return {"x_mean": self.x_mean, "x_std": self.x_std,
                "w1": self.hidden.weight, "b1": self.hidden.bias,
                "w2": self.out.weight, "b2": self.out.bias}


def save_model(model: MLP, path: str | Path, meta: dict[str, Any]) -> Path:
    """Write ``model`` and its ``meta`` (task, protocol, features, training) to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {**meta, "n_inputs": model.n_inputs, "hidden": int(model.hidden.out_features),
            "output": model.output}
    blob = {"format": FORMAT, "meta": json.dumps(meta, sort_keys=True),
            "tensors": {k: v.detach().clone().contiguous() for k, v in model.tensors().items()}}
    tmp = path.with_suffix(".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)
    return path


def load_model(path: str | Path) -> tuple[MLP, dict[str, Any]]:
    """Read a model file; :class:`ModelFileError` (one line) for anything but a valid one."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"model file {path}: not found")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        # torch's weights-only unpickler names the callable a pickle wanted to import
        why = [ln.strip() for ln in str(exc).splitlines() if "GLOBAL" in ln]
        if why:
            raise ModelFileError(f"model file {path}: refused, it carries code, not only "
                                 f"tensors ({why[0][:100]})") from None
        raise ModelFileError(f"model file {path}: unreadable or corrupt (not a tensor "
                             "file)") from None
    except (RuntimeError, EOFError, OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ModelFileError(f"model file {path}: unreadable or corrupt "
                             f"({type(exc).__name__})") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ModelFileError(f"model file {path}: not a {FORMAT} file")
    try:
        meta = json.loads(blob["meta"])
        t = blob["tensors"]
        n_in, hid, output = int(meta["n_inputs"]), int(meta["hidden"]), meta["output"]
        shapes = {"x_mean": (n_in,), "x_std": (n_in,), "w1": (hid, n_in), "b1": (hid,),
                  "w2": (1, hid), "b2": (1,)}
        for k, shp in shapes.items():
            if not isinstance(t[k], torch.Tensor) or tuple(t[k].shape) != shp:
                raise ValueError(f"tensor {k}: expected shape {shp}")
            if not torch.isfinite(t[k]).all():
                raise ValueError(f"tensor {k}: not finite")
        if not (t["x_std"] > 0).all():
            raise ValueError("tensor x_std: not positive")
        model = MLP(n_in, hid, output, t["x_mean"].numpy(), t["x_std"].numpy(),
                    dtype=t["w1"].dtype)
        with torch.no_grad():
            model.hidden.weight.copy_(t["w1"])
            model.hidden.bias.copy_(t["b1"])
            model.out.weight.copy_(t["w2"])
            model.out.bias.copy_(t["b2"])
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"model file {path}: malformed ({exc})") from None
    model.eval()
    return model, meta


def check_inputs(meta: dict[str, Any], path: str | Path, task: str, features: dict[str, Any],
                 n_features: int) -> None:
    """Refuse a model made for another task, other feature parameters or input size."""
    if meta.get("task") != task:
        raise ModelFileError(f"model file {path}: a {meta.get('task')} model, not {task}")
    if meta.get("n_inputs") != n_features:
        raise ModelFileError(f"model file {path}: expects {meta.get('n_inputs')} inputs, "
                             f"the data has {n_features}")
    if meta.get("features") != features:
        raise ModelFileError(f"model file {path}: made for other input features "
                             f"({json.dumps(meta.get('features'))} != {json.dumps(features)})")
