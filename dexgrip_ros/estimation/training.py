"""Seeded training of :class:`~dexgrip_ros.estimation.models.MLP`: L-BFGS or Adam.

The thesis trained with Levenberg-Marquardt (Matlab, 100 epochs). Here: the
mean squared error plus a small L2 penalty on the weights (``l2``; with 3
hidden units and 100 inputs an unpenalised fit to convergence chases the spike
noise of the training trials), minimised with L-BFGS and a strong-Wolfe line
search until the loss stops changing, from ``restarts`` seeded initialisations;
the one with the lowest training objective is kept. Deterministic for a seed
(one thread, float64).

``optimizer="adam"`` (the in-loop slip network: two hidden layers of 64 units on
half a million patterns, where one full-batch L-BFGS iteration costs about a second):
minibatches of ``batch`` patterns in a seeded order, ``epochs`` passes, the learning
rate ``lr`` annealed to 0 on a cosine, the same objective, in ``dtype`` (float32: half
the time of float64 at this size; the trained network is returned in float64, as every
model file is). Deterministic for a seed on one thread.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

# torch only when training runs: the estimators' run time imports this module
# (TrainConfig) without needing it
if TYPE_CHECKING:
    import torch

    from dexgrip_ros.estimation.network import MLP


@dataclass(frozen=True)
class TrainConfig:
    #: the hidden layer's width, or the widths of several layers
    hidden: int | tuple[int, ...] = 3
    l2: float = 1e-4
    restarts: int = 4
    max_iter: int = 3000
    tol: float = 1e-10
    seed: int = 0
    #: "lbfgs" (full batch, to convergence) or "adam" (minibatches; the fields below)
    optimizer: str = "lbfgs"
    epochs: int = 40
    batch: int = 512
    lr: float = 3e-3
    dtype: str = "float64"

    def __post_init__(self) -> None:
        if self.optimizer not in ("lbfgs", "adam"):
            raise ValueError(f"optimizer must be lbfgs or adam, got {self.optimizer!r}")
        if self.dtype not in ("float32", "float64"):
            raise ValueError(f"dtype must be float32 or float64, got {self.dtype!r}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["hidden"] = list(self.hidden) if isinstance(self.hidden, tuple) else self.hidden
        return d


def normalisation(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation per input (1 where an input never varies)."""
    mean = X.mean(axis=0).astype(np.float64)
    std = X.std(axis=0).astype(np.float64)
    return mean, np.where(std > 1e-12, std, 1.0)


def _objective(model: MLP, X: torch.Tensor, y: torch.Tensor, l2: float) -> torch.Tensor:
    """Mean squared error plus ``l2`` x the squared weights of every layer (not biases)."""
    import torch

    loss = torch.mean((model(X) - y) ** 2)
    if l2:
        loss = loss + l2 * sum(torch.sum(layer.weight * layer.weight)
                               for layer in model.linears())
    return loss


def _fit_once(X: torch.Tensor, y: torch.Tensor, model: MLP, cfg: TrainConfig) -> float:
    import torch

    opt = torch.optim.LBFGS(model.parameters(), lr=1.0, max_iter=cfg.max_iter,
                            tolerance_grad=1e-12, tolerance_change=cfg.tol,
                            history_size=50, line_search_fn="strong_wolfe")

    def objective() -> torch.Tensor:
        opt.zero_grad()
        loss = _objective(model, X, y, cfg.l2)
        loss.backward()
        return loss

    opt.step(objective)
    with torch.no_grad():
        return float(_objective(model, X, y, cfg.l2))


def _fit_adam(X: torch.Tensor, y: torch.Tensor, model: MLP, cfg: TrainConfig) -> float:
    import torch

    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, cfg.epochs)
    gen = torch.Generator().manual_seed(int(torch.initial_seed()))   # train() seeds it
    n = int(y.shape[0])
    for _ in range(cfg.epochs):
        order = torch.randperm(n, generator=gen)
        for i in range(0, n, cfg.batch):
            b = order[i:i + cfg.batch]
            loss = _objective(model, X[b], y[b], cfg.l2)
            opt.zero_grad()
            loss.backward()
            opt.step()
        sched.step()
    with torch.no_grad():
        return float(_objective(model, X, y, cfg.l2))


def train(X: np.ndarray, y: np.ndarray, output: str, cfg: TrainConfig | None = None
          ) -> tuple[MLP, dict[str, Any]]:
    """Fit an MLP to ``X`` [P, F] -> ``y`` [P]; returns it and a training report."""
    import torch

    from dexgrip_ros.estimation.network import MLP

    cfg = cfg or TrainConfig()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        t0 = time.perf_counter()
        mean, std = normalisation(X)
        dtype = getattr(torch, cfg.dtype)
        Xt = torch.as_tensor(X, dtype=dtype)
        yt = torch.as_tensor(y, dtype=dtype)
        fit = _fit_adam if cfg.optimizer == "adam" else _fit_once
        best, best_loss, losses = None, np.inf, []
        for k in range(cfg.restarts):
            torch.manual_seed(cfg.seed * 1000 + k)
            model = MLP(X.shape[1], cfg.hidden, output, mean, std, dtype=dtype)
            loss = fit(Xt, yt, model, cfg)
            losses.append(loss)
            if np.isfinite(loss) and loss < best_loss:
                best, best_loss = model, loss
        assert best is not None
        # trained in float32 (cfg.dtype), used in float64: the file, torch's predictions
        # and the run time's numpy forward pass are then the same numbers
        best = best.double()
        best.eval()
        report = {"config": cfg.to_dict(), "objective": best_loss, "restart_objectives": losses,
                  "n_train": int(y.size), "train_time_s": time.perf_counter() - t0}
        return best, report
    finally:
        torch.set_num_threads(threads)
