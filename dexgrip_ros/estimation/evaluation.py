"""Splits, metrics and regression plots of the estimators (thesis Fig. 5.16, 5.27, 5.28).

Splits (both seeded):

- ``pattern``: the thesis's random 90/10 partition of the patterns. For the
  slip task it leaks neighbouring increments of the same trial into the test set.
- ``trial``: whole trials held out: a random 10 % of the mu values (at least 2)
  and the last ``TRIAL_TEST_SEEDS`` seeds; the test set is the trials with a
  held-out mu *and* a held-out seed, the training set those with neither (the
  rest is used by neither), so no test trial shares its mu or its seed with
  training.

Metrics as in Matlab's ``postreg``: MSE, MAE, the correlation R of outputs and
targets, and the least-squares line output = slope x target + intercept.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.estimation.datasets import Dataset

SPLITS = ("pattern", "trial")
TEST_SHARE = 0.1
TRIAL_TEST_SEEDS = 2


def metrics(output: np.ndarray, target: np.ndarray) -> dict[str, float | int]:
    """``mae``, ``mse``, ``r``, ``slope``, ``intercept`` (output on target), ``n``."""
    a = np.asarray(output, float)
    t = np.asarray(target, float)
    n = int(t.size)
    err = a - t
    out: dict[str, float | int] = {"mae": float(np.mean(np.abs(err))) if n else float("nan"),
                                   "mse": float(np.mean(err ** 2)) if n else float("nan"),
                                   "n": n}
    if n >= 2 and np.std(t) > 0 and np.std(a) > 0:
        slope, intercept = np.polyfit(t, a, 1)
        out.update(r=float(np.corrcoef(t, a)[0, 1]), slope=float(slope),
                   intercept=float(intercept))
    else:
        out.update(r=float("nan"), slope=float("nan"), intercept=float("nan"))
    return out


def split_masks(ds: Dataset, split: str, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Boolean (train, test) masks over the patterns of ``ds``."""
    rng = np.random.default_rng(seed)
    P = ds.y.size
    if split == "pattern":
        test = np.zeros(P, bool)
        test[rng.permutation(P)[:max(1, int(round(TEST_SHARE * P)))]] = True
        return ~test, test
    if split != "trial":
        raise ValueError(f"unknown split {split!r}")
    pm, ps = ds.pattern_mu(), ds.pattern_seed()
    mus = np.unique(pm)     # of the trials that have patterns here
    seeds = np.unique(ps)
    n_mu = max(2, int(round(TEST_SHARE * mus.size)))
    if mus.size < n_mu + 1 or seeds.size < TRIAL_TEST_SEEDS + 1:
        raise ValueError("a trial split needs more mu values and seeds")
    # held-out mu: spread over the range (one random pick per stratum), never an end
    inner = mus[1:-1]
    strata = np.array_split(np.arange(inner.size), n_mu)
    test_mu = np.array([inner[rng.choice(s)] for s in strata])
    test_seed = seeds[-TRIAL_TEST_SEEDS:]
    in_mu = np.isin(np.round(pm, 6), np.round(test_mu, 6))
    in_seed = np.isin(ps, test_seed)
    return (~in_mu & ~in_seed), (in_mu & in_seed)


def plot_regression(results: dict[str, tuple[np.ndarray, np.ndarray, dict]], path: str | Path,
                    title: str, target_label: str) -> Path:
    """Output against target with the regression line, one panel per split (Fig. 5.16/5.27)."""
    from dexgrip_ros.cliutil import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 4.6), squeeze=False)
    for ax, (name, (out, tgt, m)) in zip(axes[0], results.items(), strict=True):
        lo = float(min(np.min(tgt), np.min(out), 0.0))
        hi = float(max(np.max(tgt), np.max(out)))
        ax.plot(tgt, out, "o", mfc="none", ms=4, alpha=0.6, label="data points")
        ax.plot([lo, hi], [lo, hi], "k-", lw=1, label="A = T")
        if np.isfinite(m["slope"]):
            ax.plot([lo, hi], [m["slope"] * lo + m["intercept"], m["slope"] * hi
                               + m["intercept"]], "r--", lw=1.2, label="best linear fit")
        ax.set(xlabel=f"target T ({target_label})", ylabel="output A",
               title=f"{name}: m={m['slope']:.3f}, b={m['intercept']:.4f}, R={m['r']:.4f}\n"
                     f"MAE={m['mae']:.4f}, n={m['n']}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle(title)
    return save_figure(fig, path)


def plot_histogram(share: np.ndarray, path: str | Path, title: str) -> Path:
    """Histogram of the slipping share of contact taxels (Fig. 5.28)."""
    from dexgrip_ros.cliutil import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.hist(np.asarray(share) * 100.0, bins=np.arange(-5, 106, 10), rwidth=0.85)
    ax.set(xlabel="slipping contact taxels (%)", ylabel="patterns", title=title,
           xticks=np.arange(0, 101, 10))
    ax.grid(alpha=0.3, axis="y")
    return save_figure(fig, path)


def share_histogram(share: np.ndarray) -> dict[str, Any]:
    """Counts of the slipping share in the bins 0 %, 10 %, ..., 100 % (centred)."""
    pct = np.asarray(share, float) * 100.0
    edges = np.arange(-5, 106, 10)
    counts, _ = np.histogram(pct, bins=edges)
    return {"bins_pct": list(range(0, 101, 10)), "counts": counts.tolist(),
            "share_at_most_40pct": float(np.mean(pct <= 40.0 + 1e-9)),
            "share_50_to_90pct": float(np.mean((pct > 45.0) & (pct < 95.0))),
            "share_100pct": float(np.mean(pct >= 99.999))}
