"""Metrics as Matlab's postreg, and splits that hold out whole trials."""

import numpy as np
import pytest

from dexgrip_ros.estimation import datasets as D
from dexgrip_ros.estimation.evaluation import metrics, share_histogram, split_masks


def test_metrics_regression_line():
    t = np.linspace(0, 1, 11)
    m = metrics(2 * t + 0.5, t)
    assert m["slope"] == pytest.approx(2.0) and m["intercept"] == pytest.approx(0.5)
    assert m["r"] == pytest.approx(1.0) and m["n"] == 11
    assert m["mae"] == pytest.approx(np.mean(np.abs(t + 0.5)))
    assert m["mse"] == pytest.approx(np.mean((t + 0.5) ** 2))
    m = metrics(-t, t)
    assert m["r"] == pytest.approx(-1.0)


def _fake(n_mu=20, n_seed=5, per=3):
    mus = np.round(np.linspace(0.1, 1.0, n_mu), 6)
    grid = [(m, s) for m in mus for s in range(n_seed)]
    trial = np.repeat(np.arange(len(grid)), per)
    trials = {"mu": np.array([g[0] for g in grid]), "seed": np.array([g[1] for g in grid])}
    return D.Dataset(np.zeros((trial.size, 2), np.float32), np.zeros(trial.size, np.float32),
                     trial, trials, {}, {}, [])


def test_trial_split_shares_no_mu_and_no_seed():
    ds = _fake()
    tr, te = split_masks(ds, "trial", 0)
    assert te.any() and tr.any() and not (tr & te).any()
    mu, seed = ds.pattern_mu(), ds.pattern_seed()
    assert not set(mu[te]) & set(mu[tr])
    assert not set(seed[te]) & set(seed[tr])
    assert set(np.unique(seed[te])) == {3, 4}
    assert len(set(mu[te])) == 2 and min(mu[te]) > 0.1 and max(mu[te]) < 1.0
    # whole trials: every pattern of a test trial is in the test set
    for k in np.unique(ds.trial[te]):
        assert te[ds.trial == k].all()
    tr2, te2 = split_masks(ds, "trial", 0)
    assert (te == te2).all()


def test_pattern_split_is_90_10():
    ds = _fake()
    tr, te = split_masks(ds, "pattern", 0)
    assert te.sum() == round(0.1 * ds.y.size) and (tr ^ te).all()


def test_share_histogram_bins():
    h = share_histogram(np.array([0.0, 0.0, 0.18, 0.36, 0.53, 1.0]))
    assert h["counts"][0] == 2 and h["counts"][2] == 1 and h["counts"][4] == 1
    assert h["counts"][5] == 1 and h["counts"][10] == 1
    assert h["share_100pct"] == pytest.approx(1 / 6)
    assert h["share_at_most_40pct"] == pytest.approx(4 / 6)
