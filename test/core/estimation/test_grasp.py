"""Friction, in-grasp protocol: trials through the preload, the estimator, the committed model."""

import argparse
import dataclasses

import numpy as np
import pytest

from dexgrip_ros.control.preload import PreloadParams
from dexgrip_ros.core.sensing import UnitTable
from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import grasp
from dexgrip_ros.estimation import graspdata as GD
from dexgrip_ros.estimation.cli import register_commands
from dexgrip_ros.estimation.inference import _NumpyMLP
from dexgrip_ros.estimation.models import MLP, ModelFileError, load_model, save_model
from dexgrip_ros.estimation.pipeline import model_paths


def _small_params():
    p = GD.default_params()
    p.update(mu=[0.2, 1.2, 0.25], trials_per_mu=1, different_share=1.0)
    return p


@pytest.fixture(scope="module")
def small():
    """Five grasps (the odd digit's mu drawn from the grid), and one re-run's blocks."""
    params = _small_params()
    conds = GD.trial_conditions(params)
    trials = [GD.grasp_trial(params, c) for c in conds]
    return params, conds, trials, GD.run_preload(conds[1], params)


def _model(tmp_path, params, inputs=None, name="g.pt", **meta):
    feats = grasp.feature_params(params, inputs)
    n = grasp.n_features(feats)
    rng = np.random.default_rng(0)
    m = MLP(n, 3, "linear", rng.uniform(0, 2, n), rng.uniform(0.5, 2, n))
    with __import__("torch").no_grad():
        for prm in m.parameters():
            prm.copy_(__import__("torch").as_tensor(rng.normal(0, 0.3, tuple(prm.shape))))
    path = save_model(m, tmp_path / name, {"task": "friction", "protocol": "grasp",
                                           "features": feats, **meta})
    return path, m


def test_trials_run_the_preload_and_keep_both_faces(small):
    params, conds, trials, (taxels, spikes, pops, info) = small
    W = PreloadParams().window_ticks
    assert [c["k"] for c in conds] == [0, 1, 2, 3, 4]
    assert any(c["mu_thumb"] != c["mu_finger"] for c in conds)   # different_share = 1
    for c, t in zip(conds, trials, strict=True):
        np.testing.assert_array_equal(t["y"], np.float32([c["mu_thumb"], c["mu_finger"]]))
        assert t["X"].shape == (2, GD.n_raw(params, W))
        a, b = t["info"]["window"]
        assert b - a + 1 == W and a == t["info"]["contact_tick"] + 1
    for d in ("thumb", "finger"):
        assert len(spikes[d]) == W and len(taxels[d]) == W
        # the window is the press: the digit's force rises to the preload's peak
        f = [float(tb.normal_n[-1].sum()) for tb in taxels[d]]
        assert f[-1] > 4.0 and f[0] < f[-1]
        assert sum(int(s.unit_index.size) for s in spikes[d]) > 0
    # a re-run gives the same pattern (seeded per trial)
    again = np.stack([GD.digit_raw(taxels[d], spikes[d], pops[d].units, pops[d].pitch_m, params)
                      for d in ("thumb", "finger")]).astype(np.float32)
    np.testing.assert_array_equal(again, trials[1]["X"])


def test_faces_slide_at_a_kinetic_friction_below_their_static_one(small, monkeypatch):
    """Real materials have mu_d = 0.80-0.90 mu_s (config/materials.yaml): so do the grasps'
    faces (drawn per face from ``mu_dynamic_share``), and the target stays mu_s."""
    params = GD.default_params()
    lo, hi = params["mu_dynamic_share"]
    assert (lo, hi) == (0.8, 1.0)
    conds = GD.trial_conditions(params)
    mu = np.array([[c["mu_thumb"], c["mu_finger"]] for c in conds])
    mu_d = np.array([[c["mu_dynamic_thumb"], c["mu_dynamic_finger"]] for c in conds])
    share = mu_d / mu
    assert (mu_d < mu).mean() > 0.99                      # = only where rounding gives mu
    assert (mu_d <= mu).all()
    assert share.min() >= lo - 5e-4 / mu.min() and share.max() <= hi
    assert 0.88 < share.mean() < 0.92 and share.std() > 0.05           # spread over the range
    assert np.abs(share[:, 0] - share[:, 1]).mean() > 0.03             # drawn per face
    # the draw has a generator of its own: the rest of the grid does not depend on it
    fixed = GD.trial_conditions(dict(params, mu_dynamic_share=[0.85, 0.85]))
    drop = ("mu_dynamic_thumb", "mu_dynamic_finger")
    assert [{k: v for k, v in c.items() if k not in drop} for c in fixed] == \
        [{k: v for k, v in c.items() if k not in drop} for c in conds]
    assert fixed[7]["mu_dynamic_finger"] == round(0.85 * fixed[7]["mu_finger"], 4)
    # the world's object carries them
    for c in conds[:50]:
        faces = GD.spec_of(c, params).face_materials
        for d in ("thumb", "finger"):
            assert faces[d].mu_static == c[f"mu_{d}"]
            assert faces[d].mu_dynamic == c[f"mu_dynamic_{d}"]
    # the trial table records them, the target is the static mu
    sp, sconds, strials, _ = small
    monkeypatch.setattr(GD.datasets, "run_trials", lambda fn, work, *a, **k: strials)
    ds = GD.generate(sp)
    np.testing.assert_array_equal(ds.trials["mu_dynamic"], [c["mu_dynamic_thumb"] for c in sconds])
    np.testing.assert_array_equal(ds.trials["mu_dynamic_finger"],
                                  [c["mu_dynamic_finger"] for c in sconds])
    assert (ds.trials["mu_dynamic"] < ds.trials["mu"]).all()
    np.testing.assert_array_equal(ds.y[0::2], np.float32(ds.trials["mu"]))
    with pytest.raises(UserError, match="mu_dynamic_share"):
        GD.trial_conditions(dict(params, mu_dynamic_share=[0.9, 1.1]))


@pytest.mark.parametrize("inputs", [grasp.INPUTS,
                                    {"sources": ["SA_I", "FA_I"], "ticks": [3, 12],
                                     "compress": 2, "log": True}])
def test_estimator_reproduces_the_dataset_and_the_model(tmp_path, small, inputs):
    params, _conds, trials, (_tx, spikes, pops, _info) = small
    path, m = _model(tmp_path, params, inputs)
    W = PreloadParams().window_ticks
    X = GD.select(trials[1]["X"], inputs, params["rings"], W)
    model, _ = load_model(path)
    for j, d in enumerate(("thumb", "finger")):
        for units in (UnitTable.from_units(pops[d].units), pops[d].units):
            est = grasp.GraspFrictionEstimator.from_file(path, units, dt=1e-3)
            assert est.window_ticks == W
            x = est.features(spikes[d])
            np.testing.assert_array_equal(x, X[j])              # the dataset's pattern
            mu = est.estimate(spikes[d])
            assert mu == _NumpyMLP(model)(X[j])                  # bit for bit
            assert mu == pytest.approx(float(model.predict(X[j:j + 1])[0]), rel=1e-12)


def test_estimator_refuses_bad_models_and_blocks(tmp_path, small):
    params, _conds, _trials, (_tx, spikes, pops, _info) = small
    units = UnitTable.from_units(pops["thumb"].units)
    path, _ = _model(tmp_path, params)
    with pytest.raises(ModelFileError, match=r"another preload \(peak_n 6 != 5\)"):
        grasp.GraspFrictionEstimator.from_file(path, units,
                                               preload=PreloadParams(peak_n=5.0))
    other = dict(params, preload=dataclasses.asdict(PreloadParams(settle_s=0.05)))
    p2, _ = _model(tmp_path, other, name="other.pt")
    with pytest.raises(ModelFileError, match="another preload"):
        grasp.GraspFrictionEstimator.from_file(p2, units)
    with pytest.raises(ModelFileError, match="not friction/grasp"):
        grasp.GraspFrictionEstimator.from_file(model_paths("friction", "thesis-rings")["trial"],
                                               units)
    with pytest.raises(ModelFileError, match="not friction/grasp"):
        grasp.GraspFrictionEstimator.from_file(model_paths("slip", "loop")["trial"], units)
    p3, _ = _model(tmp_path, params, {"sources": ["FA_I", "Q"], "ticks": [1, 12],
                                      "compress": 1, "log": True}, name="forces.pt")
    with pytest.raises(ModelFileError, match="reads taxel forces"):
        grasp.GraspFrictionEstimator.from_file(p3, units)
    # a model whose stored input count does not match its features
    feats = grasp.feature_params(params)
    bad = save_model(MLP(7, 3, "linear"), tmp_path / "bad.pt",
                     {"task": "friction", "protocol": "grasp", "features": feats})
    with pytest.raises(ModelFileError, match="expects 7 inputs"):
        grasp.GraspFrictionEstimator.from_file(bad, units)
    with pytest.raises(ModelFileError, match="not found"):
        grasp.GraspFrictionEstimator.from_file(tmp_path / "missing.pt", units)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(path.read_bytes()[:300])
    with pytest.raises(ModelFileError, match="unreadable or corrupt"):
        grasp.GraspFrictionEstimator.from_file(junk, units)
    est = grasp.GraspFrictionEstimator.from_file(path, units)
    with pytest.raises(UserError, match="expected 12"):
        est.estimate(spikes["thumb"][:-1])
    from dexgrip_ros.afferents.model import SpikeBlock

    odd = SpikeBlock(np.zeros(0, np.int32), np.zeros(0, np.int32), 10, 5, 0.0, 1e-3)
    with pytest.raises(UserError, match="units, the estimator was built"):
        est.estimate([odd] * 12)
    slow = dataclasses.replace(spikes["thumb"][0], dt=2e-3)
    with pytest.raises(UserError, match="dt"):
        est.estimate([slow] * 12)


def test_trial_split_holds_out_mu_and_objects():
    try:
        ds = GD.get(None, regenerate=False) if _cached() else None
    except UserError as exc:          # cached by other code: not regenerated in make test
        pytest.skip(f"the default grasp dataset is stale here ({exc})")
    if ds is None:
        pytest.skip("the default grasp dataset is not cached here")
    tr, te = grasp.split_masks(ds, "trial")
    keys = grasp.object_key(ds)
    test_mu = set(np.round(ds.y[te].astype(float), 6))
    assert not test_mu & set(np.round(ds.y[tr].astype(float), 6))
    assert not set(keys[ds.trial[te]]) & set(keys[ds.trial[tr]])
    assert not (tr & te).any()


def _cached() -> bool:
    from dexgrip_ros.estimation import datasets

    return (datasets.cache_dir() / f"{datasets.cache_name(GD.default_params())}.npz").is_file()


def test_committed_grasp_model_reproduces_its_committed_metrics():
    res = grasp.check_committed()
    for split in ("trial", "pattern"):
        got, want = res[split], res[split]["committed"]
        for k in ("mae", "mse", "r", "slope", "intercept", "n"):
            assert got[k] == pytest.approx(want[k], rel=1e-9, abs=1e-12), (split, k)


def test_committed_grasp_model_loads_with_the_default_preload(small):
    _params, _conds, _trials, (_tx, spikes, pops, _info) = small
    est = grasp.GraspFrictionEstimator.from_file(None, UnitTable.from_units(pops["thumb"].units))
    assert est.window_ticks == PreloadParams().window_ticks
    assert 0.0 < est.estimate(spikes["thumb"]) < 2.0


@pytest.mark.parametrize("argv,msg", [
    (["eval", "slip", "--protocol", "grasp"], "the in-grasp protocol is friction's"),
    (["eval", "friction", "--protocol", "grasp", "--mu-values", "0.5"], "--mu-values"),
])
def test_cli_refusals(argv, msg):
    parser = argparse.ArgumentParser(prog="dexgrip")
    register_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    with pytest.raises(UserError, match=msg):
        args.func(args)


def test_committed_grasp_test_set_is_what_the_code_generates():
    """A committed test pattern, re-simulated from its trial id, is the same bit for bit."""
    params = GD.default_params()
    with np.load(model_paths("friction", "grasp")["testset"]) as z:
        X, y, trial, digit = z["X_trial"], z["y_trial"], z["trial_trial"], z["digit_trial"]
    i = 0
    cond = GD.trial_conditions(params)[int(trial[i])]
    res = GD.grasp_trial(params, cond)
    j = int(digit[i])
    assert res["y"][j] == y[i]
    x = GD.select(res["X"][j:j + 1], grasp.INPUTS, params["rings"], PreloadParams().window_ticks)
    np.testing.assert_array_equal(x[0], X[i])
