"""Datasets: the thesis's features, trial ids and seeds, the on-disk cache."""

import json

import numpy as np
import pytest

from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import datasets as D


def small_friction(**kw):
    p = D.default_params("friction")
    p.update(mu={"values": [0.1, 1.0]}, seeds=[0], **kw)
    return p


def test_friction_features_fold_and_compress():
    K, C = 100, 19
    fa = np.zeros((K, C), bool)
    fa[3, 9] = True          # apex, interval 0
    fa[15, 10] = True        # x = +1 mm, interval 1
    fa[16, 8] = True         # x = -1 mm (mirror of col 10), interval 1
    fa[99, 18] = True        # x = +9 mm, last interval
    x = D.friction_features(fa, 10, fold=True).reshape(10, 10)   # [taxel, interval]
    assert x.sum() == 4 and x[0, 0] == 1 and x[1, 1] == 2 and x[9, 9] == 1
    x = D.friction_features(fa, 10, fold=False).reshape(10, 10)
    assert x[1, 1] == 1 and x.sum() == 3    # the thesis's half line only
    # ceil(K / c) intervals when c does not divide K
    assert D.friction_features(fa[:95], 10, fold=True).size == 100


def test_trial_seeds_are_independent_per_trial():
    seeds = {D.trial_seed(mu, s) for mu in (0.1, 0.105, 0.5) for s in (0, 1)}
    assert len(seeds) == 6
    assert D.trial_seed(0.1, 0) == D.trial_seed(0.1, 0)


def test_press_trial_carries_the_friction_signature():
    p = small_friction()
    lo = D.friction_trial(p, 0.1, 0)["X"]
    hi = D.friction_trial(p, 1.0, 0)["X"]
    assert lo.shape == hi.shape == (1, 100)
    # more FA-I spikes from the flattening shear at high friction (6 N press)
    assert hi.sum() > lo.sum() + 10
    rings = D.friction_trial({**p, "afferents": "rings"}, 1.0, 0)["X"]
    assert rings.sum() > 5 * hi.sum()     # every FA-I of the pad, not one line


def test_generate_keeps_trial_ids():
    ds = D.generate(small_friction(), jobs=1)
    assert ds.X.shape == (2, 100) and ds.n_trials == 2
    np.testing.assert_allclose(ds.y, [0.1, 1.0], rtol=1e-6)
    assert list(ds.trials["mu"][ds.trial]) == pytest.approx([0.1, 1.0])
    assert set(ds.trials) == {"mu", "seed", "object", "protocol"}


def test_cache_reuses_regenerates_and_refuses(tmp_path, monkeypatch):
    p = small_friction()
    ds = D.get(p, tmp_path, jobs=1)
    (path,) = tmp_path.glob("*.npz")

    def no_generate(*a, **k):
        raise AssertionError("regenerated a valid cache")

    monkeypatch.setattr(D, "generate", no_generate)
    again = D.get(p, tmp_path)
    np.testing.assert_array_equal(again.X, ds.X)
    # a cache whose JSON says other parameters is regenerated, never reused
    meta = json.loads(path.with_suffix(".json").read_text())
    meta["params"]["depth_ratio"] = 0.05
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(UserError, match="other parameters .*depth_ratio"):
        D.load(path, p)
    with pytest.raises(UserError, match="other parameters"):
        D.get(p, tmp_path, regenerate=False)
    monkeypatch.undo()
    logs = []
    D.get(p, tmp_path, jobs=1, log=logs.append)
    assert len(logs) == 1 and "regenerating" in logs[0]
    assert D.load(path, p).params == p
    # other code version, corrupt file, missing file
    meta = json.loads(path.with_suffix(".json").read_text())
    meta["code_version"] = "0" * 16
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(UserError, match="other code"):
        D.load(path, p)
    path.write_bytes(b"not an npz")
    with pytest.raises(UserError, match="corrupt"):
        D.load(path, check_version=False)
    with pytest.raises(UserError, match="not found"):
        D.load(tmp_path / "nothing.npz")


def test_fresh_params_validate():
    p = D.fresh_params("friction", "thesis", [0.33, 0.77], 42)
    assert list(D.mu_values(p)) == [0.33, 0.77] and p["seeds"] == [42]
    assert D.cache_name(p) != D.cache_name(D.default_params("friction"))
    with pytest.raises(UserError, match="outside"):
        D.fresh_params("friction", "thesis", [1.5], 0)
    with pytest.raises(UserError, match="unknown protocol"):
        D.default_params("slip", "thesis-rings")


def test_slip_trial_targets_follow_the_mechanics():
    p = D.default_params("slip")
    lo = D.slip_trial(p, 0.5, 0)
    hi = D.slip_trial(p, 0.9, 0)
    for r in (lo, hi):
        assert r["X"].shape[1] == 38 and r["X"].shape[0] == r["y"].size
        assert np.all((r["y"] >= 0) & (r["y"] <= 1))
        # targets are k / (contact taxels of the line)
        np.testing.assert_allclose(r["y"] * r["contact"], np.rint(r["y"] * r["contact"]),
                                   atol=1e-5)
        assert set(np.unique(r["digit"])) == {0, 1}
    # mu 0.5 cannot hold the load: the whole line slides; mu 0.9 lifts with partial slip
    assert lo["y"].max() == 1.0
    assert 0.1 < hi["y"].max() <= 0.5
    forces = D.slip_trial(D.default_params("slip", "thesis-forces"), 0.9, 0)
    np.testing.assert_array_equal(forces["y"], hi["y"])      # the same lift, other inputs
    assert forces["X"].shape[1] == 38 and forces["X"][:, 19:].max() > 0.01


def test_a_protocol_with_its_own_generator_and_version_shares_the_cache_logic(tmp_path):
    """The in-loop protocol caches through D.get with its own code version (loopdata)."""
    p = small_friction()
    made = []

    def generator(params, jobs=None):
        made.append(params)
        return D.generate(params, jobs=1)

    D.get(p, tmp_path, generator=generator, version="a" * 16)
    D.get(p, tmp_path, generator=generator, version="a" * 16)      # reused
    assert len(made) == 1
    with pytest.raises(UserError, match="other code .*now bbbb"):  # made by other code
        D.get(p, tmp_path, regenerate=False, generator=generator, version="b" * 16)
    with pytest.raises(UserError, match="other code"):   # nor is it this module's version
        D.get(p, tmp_path, regenerate=False)


def test_rings_features_carry_mu_in_the_slip_annulus():
    """thesis-rings inputs: every FA-I in its radius ring; mu lives in the outer rings.

    The press's inner rings stick whatever mu (equal counts), the annulus that slips
    carries mu (its shear is mu p): a broken unit-to-ring map, ring order or
    compression moves these counts. Above mu ~ 0.6 the rings where the boundary moves
    fire at the FA-I's 300 imp/s cap (docs/ESTIMATION.md): ring 4 no longer changes.
    """
    from dexgrip_ros.afferents.model import AfferentPopulation

    p = D.default_params("friction", "thesis-rings")
    pop = AfferentPopulation(19, 19)
    ch = D.unit_channels(pop.units, pop.pitch_m, p)
    # the apex, then rings k - 1/2 <= r / pitch < k + 1/2 up to 9 mm (channel 9 + k)
    np.testing.assert_array_equal(np.bincount(ch[ch >= 0] - 9),
                                  [1, 8, 12, 16, 32, 28, 40, 40, 48, 68])
    X = {mu: D.friction_trial(p, mu, 0)["X"][0].reshape(10, 20) for mu in (0.2, 0.6, 1.0)}
    lo, mid, hi = (X[m].sum(axis=1) for m in (0.2, 0.6, 1.0))   # per ring, whole press
    assert abs(mid[0] - lo[0]) <= 3            # the apex sticks at both
    assert mid[4] > lo[4] + 80 and mid[3] > lo[3] + 25      # the slip annulus: more at 0.6
    assert abs(hi[4] - mid[4]) < 0.05 * mid[4] and hi[5] > mid[5] + 10   # saturated ring 4
    assert lo[9] == mid[9] == hi[9] == 0       # outside the 2.5 mm press's contact
    # time: a ring fires only once the contact has reached it (5 ms intervals)
    assert X[0.6][8, :15].sum() == 0 and X[0.6][8, 15:].sum() > 0


def test_slow_press_keeps_the_rings_under_the_fa_i_cap():
    """thesis-rings-slow: the same 2.5 mm in 300 ms; mu 0.7 and 1.0 differ in ring 6,
    which the 100 ms press drives to the cap at both (docs/ESTIMATION.md, "Where the
    friction error is"; measured seed 0: +6 spikes at 100 ms, +124 at 300 ms)."""
    p = D.default_params("friction", "thesis-rings-slow")
    assert p["increments"] == 300 and len(D.feature_names(p)) == 200
    fast = D.default_params("friction", "thesis-rings")
    r = {}
    for name, q in (("slow", p), ("fast", fast)):
        a, b = (D.friction_trial(q, mu, 0)["X"][0].reshape(10, 20).sum(axis=1)
                for mu in (0.7, 1.0))
        r[name] = b[6] - a[6]                   # ring 6, whole press
    assert abs(r["fast"]) < 20 and r["slow"] > 60, r
