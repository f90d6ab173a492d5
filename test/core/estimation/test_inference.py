"""The run-time estimators give the models' outputs on the dataset patterns."""

import numpy as np
import pytest

from dexgrip_ros.afferents.model import AfferentPopulation, SpikeBlock
from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import datasets as D
from dexgrip_ros.estimation.inference import FrictionEstimator, SlipEstimator
from dexgrip_ros.estimation.models import MLP, ModelFileError, load_model, save_model
from dexgrip_ros.estimation.pipeline import feature_params


def _slip_model(tmp_path, params, window_s):
    p = dict(params, window_s=window_s)
    torch_model = MLP(38, 3, "logistic", np.full(38, 0.5), np.full(38, 0.7))
    path = save_model(torch_model, tmp_path / "slip.pt",
                      {"task": "slip", "features": feature_params(p)})
    return path, p


@pytest.mark.parametrize("window_s", [0.010, 0.025])
def test_slip_estimator_streams_the_dataset_inputs(tmp_path, window_s):
    """Fed 1 ms and 7 ms blocks, it sees the dataset's window counts at each increment."""
    rng = np.random.default_rng(0)
    pop = AfferentPopulation(19, 19, dt=1e-3, seed=0)
    T = 200
    spikes = rng.random((T, pop.n_units)) < 0.05
    path, p = _slip_model(tmp_path, D.default_params("slip"), window_s)
    ch = D.unit_channels(pop.units, pop.pitch_m, p)
    counts = D.channel_counts(spikes, ch, 38)
    W = int(round(window_s / 1e-3))
    model, _ = load_model(path)
    for block_len in (1, 7):
        est = SlipEstimator.from_file(path, pop.units, dt=1e-3)
        t = 0
        while t < T:
            n = min(block_len, T - t)
            u, b = np.nonzero(spikes[t:t + n].T)
            order = np.lexsort((u, b))
            blk = SpikeBlock(u[order].astype(np.int32), b[order].astype(np.int32), n,
                             pop.n_units, t * 1e-3, 1e-3)
            share = est.update(blk)
            t += n
            want = counts[max(0, t - W):t].sum(0)
            np.testing.assert_array_equal(est.window_counts(), want)
            assert share == pytest.approx(float(model.predict(want[None])[0]), rel=1e-9)
    with pytest.raises(UserError, match="units"):
        est.update(SpikeBlock(np.zeros(0, np.int32), np.zeros(0, np.int32), 1, 10, 0, 1e-3))
    with pytest.raises(UserError, match="dt"):
        est.update(SpikeBlock(np.zeros(0, np.int32), np.zeros(0, np.int32), 1, pop.n_units,
                              0, 2e-3))


def test_friction_estimator_matches_the_dataset_pattern(tmp_path):
    p = D.default_params("friction")
    trial = D.friction_trial(p, 0.4, 3)
    model = MLP(100, 3, "linear", np.full(100, 2.0), np.full(100, 3.0))
    path = save_model(model, tmp_path / "f.pt", {"task": "friction",
                                                 "features": feature_params(p)})
    # rebuild the trial's spikes the way friction_trial does
    from dexgrip_ros.sim.experiments import run_press

    res = run_press(0.4, seed=D.trial_seed(0.4, 3))
    pop = AfferentPopulation(19, 19, seed=D.trial_seed(0.4, 3, 1))
    spikes = pop.process(*(np.asarray(res[k], np.float32)
                           for k in ("normal_n", "shear_x_n", "shear_y_n")), t0=0.0).dense()
    est = FrictionEstimator.from_file(path, pop.units)
    np.testing.assert_array_equal(est.inputs(spikes), trial["X"][0])
    assert est.estimate(spikes) == pytest.approx(float(model.predict(trial["X"])[0]))
    with pytest.raises(UserError, match="increments"):
        est.estimate(spikes[:50])
    with pytest.raises(ModelFileError, match="a friction model, not slip"):
        SlipEstimator.from_file(path, pop.units)


def test_committed_models_load_as_estimators():
    pop = AfferentPopulation(19, 19)
    slip = SlipEstimator.from_file(None, pop.units)
    share = slip.update(SpikeBlock(np.zeros(0, np.int32), np.zeros(0, np.int32), 1,
                                   pop.n_units, 0.0, 1e-3))
    assert 0.0 <= share <= 1.0
    for protocol, increments in (("thesis", 100), ("thesis-rings", 100),
                                 ("thesis-rings-slow", 300)):
        fric = FrictionEstimator.from_file(None, pop.units, protocol=protocol)
        assert np.isfinite(fric.estimate(np.zeros((increments, pop.n_units), bool)))
