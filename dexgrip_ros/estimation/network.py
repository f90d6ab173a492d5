"""The estimators' network as a PyTorch module (training and evaluation).

Imported only where torch is needed: the run-time estimators read a model file's
weights with :func:`dexgrip_ros.estimation.modelfile.read_weights` (numpy, no torch);
:mod:`dexgrip_ros.estimation.models` gives this class as ``models.MLP``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from dexgrip_ros.estimation.modelfile import OUTPUTS, hidden_widths


class MLP(torch.nn.Module):
    """Normalise -> (Linear -> tanh) per hidden layer -> Linear(last, 1) -> output.

    ``hidden``: the width of the one hidden layer (the thesis's network: 3 units), or
    the widths of several (the in-loop slip estimator's, docs/ESTIMATION.md). The
    tensors are named ``w1, b1, ..., wK, bK`` from the input on (K = layers + 1), so a
    one-layer network's file is the same as before deeper ones existed.
    """

    def __init__(self, n_inputs: int, hidden: int | Sequence[int] = 3, output: str = "linear",
                 x_mean: np.ndarray | None = None, x_std: np.ndarray | None = None,
                 dtype: torch.dtype = torch.float64) -> None:
        super().__init__()
        if output not in OUTPUTS:
            raise ValueError(f"output must be one of {OUTPUTS}, got {output!r}")
        widths = hidden_widths(hidden)
        self.output = output
        sizes = [n_inputs, *widths]
        #: the first hidden layer; ``deep`` the ones after it; ``out`` the output layer
        self.hidden = torch.nn.Linear(sizes[0], sizes[1], dtype=dtype)
        self.deep = torch.nn.ModuleList(torch.nn.Linear(a, b, dtype=dtype)
                                        for a, b in zip(sizes[1:-1], sizes[2:], strict=True))
        self.out = torch.nn.Linear(sizes[-1], 1, dtype=dtype)
        mean = np.zeros(n_inputs) if x_mean is None else x_mean
        std = np.ones(n_inputs) if x_std is None else x_std
        self.register_buffer("x_mean", torch.as_tensor(np.asarray(mean), dtype=dtype))
        self.register_buffer("x_std", torch.as_tensor(np.asarray(std), dtype=dtype))

    @property
    def n_inputs(self) -> int:
        return int(self.hidden.in_features)

    @property
    def widths(self) -> list[int]:
        """The hidden layers' widths, input side first."""
        return [int(self.hidden.out_features), *(int(la.out_features) for la in self.deep)]

    def linears(self) -> list[torch.nn.Linear]:
        """Every linear layer, input side first (the output layer last)."""
        return [self.hidden, *self.deep, self.out]

    def pre(self, x: torch.Tensor) -> torch.Tensor:
        """The output layer's input (before the logistic, for a logistic model)."""
        h = torch.tanh(self.hidden((x - self.x_mean) / self.x_std))
        for layer in self.deep:
            h = torch.tanh(layer(h))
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
        out = {"x_mean": self.x_mean, "x_std": self.x_std}
        for i, layer in enumerate(self.linears(), 1):
            out[f"w{i}"], out[f"b{i}"] = layer.weight, layer.bias
        return out
