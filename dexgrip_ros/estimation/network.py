"""The thesis's estimator network as a PyTorch module (training and evaluation).

Imported only where torch is needed: the run-time estimators read a model file's
weights with :func:`dexgrip_ros.estimation.modelfile.read_weights` (numpy, no torch);
:mod:`dexgrip_ros.estimation.models` gives this class as ``models.MLP``.
"""

from __future__ import annotations

import numpy as np
import torch

from dexgrip_ros.estimation.modelfile import OUTPUTS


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
