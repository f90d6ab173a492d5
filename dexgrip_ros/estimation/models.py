"""The thesis's estimator network and its file format (tensors only, never code).

:class:`MLP`: inputs normalised by the training set's mean and standard
deviation (stored with the weights), one hidden layer of tanh units (3 in the
thesis, §5.2/§5.3) or several (the in-loop slip estimator), one output: linear for
mu, logistic for the slipping share.

A model file (``.pt``) is written by :func:`save_model` with ``torch.save`` of a
plain dict — ``format``, ``meta`` (a JSON string) and ``tensors`` (name ->
tensor) — and read by :func:`~dexgrip_ros.estimation.modelfile.read_weights` (no
torch: a restricted unpickler that, like ``torch.load(weights_only=True)``, refuses
any pickle that would run code); :func:`load_model` makes the torch module of it.
This module imports torch only for :class:`MLP` (``estimation/network.py``),
:func:`save_model` and :func:`load_model`, so the numpy run-time estimators never
import it. Its metadata says what the inputs are (task, protocol, feature
parameters); :func:`check_inputs` refuses data of another shape or made with other
feature parameters.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dexgrip_ros.estimation.modelfile import (  # noqa: F401  (re-exported)
    FORMAT,
    OUTPUTS,
    ModelFileError,
    Weights,
    read_weights,
)

if TYPE_CHECKING:
    from dexgrip_ros.estimation.network import MLP


def __getattr__(name: str):
    # ``models.MLP`` imports torch only when the network itself is asked for: the
    # run-time estimators read weights without it (modelfile.read_weights)
    if name == "MLP":
        from dexgrip_ros.estimation.network import MLP

        return MLP
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def save_model(model: MLP, path: str | Path, meta: dict[str, Any]) -> Path:
    """Write ``model`` and its ``meta`` (task, protocol, features, training) to ``path``."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    widths = model.widths
    meta = {**meta, "n_inputs": model.n_inputs,
            "hidden": widths[0] if len(widths) == 1 else widths, "output": model.output}
    blob = {"format": FORMAT, "meta": json.dumps(meta, sort_keys=True),
            "tensors": {k: v.detach().clone().contiguous() for k, v in model.tensors().items()}}
    tmp = path.with_suffix(".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)
    return path


def load_model(path: str | Path) -> tuple[MLP, dict[str, Any]]:
    """Read a model file as the torch module; :class:`ModelFileError` (one line) if invalid.

    The file is read and checked by :func:`~dexgrip_ros.estimation.modelfile.read_weights`
    (without torch); this only builds the module of its weights.
    """
    import torch

    from dexgrip_ros.estimation.network import MLP

    w, meta = read_weights(path)
    t = {k: torch.as_tensor(v.copy()) for k, v in w.tensors.items()}
    widths = [int(wk.shape[0]) for wk, _ in w.layers()[:-1]]
    model = MLP(w.n_inputs, widths, w.output, t["x_mean"].numpy(), t["x_std"].numpy(),
                dtype=t["w1"].dtype)
    with torch.no_grad():
        for i, layer in enumerate(model.linears(), 1):
            layer.weight.copy_(t[f"w{i}"])
            layer.bias.copy_(t[f"b{i}"])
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
