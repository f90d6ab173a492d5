"""Seeded full-batch L-BFGS training of :class:`~dexgrip_ros.estimation.models.MLP`.

The thesis trained with Levenberg-Marquardt (Matlab, 100 epochs). Here: the
mean squared error plus a small L2 penalty on the weights (``l2``; with 3
hidden units and 100 inputs an unpenalised fit to convergence chases the spike
noise of the training trials), minimised with L-BFGS and a strong-Wolfe line
search until the loss stops changing, from ``restarts`` seeded initialisations;
the one with the lowest training objective is kept. Deterministic for a seed
(one thread, float64).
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
    hidden: int = 3
    l2: float = 1e-4
    restarts: int = 4
    max_iter: int = 3000
    tol: float = 1e-10
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def normalisation(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation per input (1 where an input never varies)."""
    mean = X.mean(axis=0).astype(np.float64)
    std = X.std(axis=0).astype(np.float64)
    return mean, np.where(std > 1e-12, std, 1.0)


def _fit_once(X: torch.Tensor, y: torch.Tensor, model: MLP, cfg: TrainConfig) -> float:
    import torch

    opt = torch.optim.LBFGS(model.parameters(), lr=1.0, max_iter=cfg.max_iter,
                            tolerance_grad=1e-12, tolerance_change=cfg.tol,
                            history_size=50, line_search_fn="strong_wolfe")
    weights = [model.hidden.weight, model.out.weight]

    def objective() -> torch.Tensor:
        opt.zero_grad()
        loss = torch.mean((model(X) - y) ** 2)
        loss = loss + cfg.l2 * sum(torch.sum(w * w) for w in weights)
        loss.backward()
        return loss

    opt.step(objective)
    with torch.no_grad():
        loss = torch.mean((model(X) - y) ** 2) + cfg.l2 * sum(torch.sum(w * w) for w in weights)
    return float(loss)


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
        Xt = torch.as_tensor(X, dtype=torch.float64)
        yt = torch.as_tensor(y, dtype=torch.float64)
        best, best_loss, losses = None, np.inf, []
        for k in range(cfg.restarts):
            torch.manual_seed(cfg.seed * 1000 + k)
            model = MLP(X.shape[1], cfg.hidden, output, mean, std)
            loss = _fit_once(Xt, yt, model, cfg)
            losses.append(loss)
            if np.isfinite(loss) and loss < best_loss:
                best, best_loss = model, loss
        assert best is not None
        best.eval()
        report = {"config": cfg.to_dict(), "objective": best_loss, "restart_objectives": losses,
                  "n_train": int(y.size), "train_time_s": time.perf_counter() - t0}
        return best, report
    finally:
        torch.set_num_threads(threads)
