"""The in-loop slip estimator's fast path against the reference, block by block.

:class:`LoopSlipEstimator` computes each tick's network input incrementally in one
compiled call (``estimation/loopkernel.py``). The reference is the dataset's own code
on the whole stream so far -- ``loopdata.window_features`` of every bin's channel
counts, ``force_features`` of the block's last frame, ``memory_features`` of the tick
ends -- and the torch network (``models.load_model``). The input must be the
reference's **bit for bit**, the share the torch forward's to 1e-12, on generated
blocks (the afferent benchmark's worst case, any block size, buffers compacted often)
and on recorded ones (``bags/scripted_lift``, decoded as estimator_node decodes them).
"""

from pathlib import Path

import numpy as np
import pytest

from dexgrip_ros.afferents.bench import stimulus
from dexgrip_ros.afferents.model import AfferentPopulation, SpikeBlock
from dexgrip_ros.core.sensing import TaxelBlock, UnitTable
from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import loop
from dexgrip_ros.estimation import loopdata as LD
from dexgrip_ros.estimation.pipeline import model_paths

BAG = Path(__file__).resolve().parents[3] / "bags" / "scripted_lift"


@pytest.fixture(scope="module")
def model():
    return loop.load_model(model_paths("slip", "loop")["trial"])   # the torch MLP, meta


def _reference(params, units, stream):
    """Reference inputs at the end of every (spike block, taxel block) of ``stream``."""
    ch = LD.unit_channels(units.unit_class, units.x_m, units.y_m, params)
    T = sum(b.n_bins for b, _ in stream)
    bins = np.zeros((T, LD.n_channels(params)))
    fz, fx, fy = (np.concatenate([getattr(t, k) for _, t in stream])
                  for k in ("normal_n", "shear_x_n", "shear_y_n"))
    W = LD.window_bins(params, stream[0][0].dt)
    tb = int(round(params["tick_s"] / stream[0][0].dt))
    out, s = [], 0
    for block, _ in stream:
        np.add.at(bins, (s + block.bin_index.astype(np.int64), ch[block.unit_index]), 1.0)
        end = s + block.n_bins - 1
        ticks = np.arange(tb - 1, end + 1, tb)
        heads = LD.force_head(fz[ticks], fx[ticks], fy[ticks], params) if ticks.size \
            else np.zeros((0, 2))
        now = None if (end + 1) % tb == 0 else \
            LD.force_head(fz[end:end + 1], fx[end:end + 1], fy[end:end + 1], params)[0]
        out.append(np.concatenate([
            LD.window_features(bins, np.array([end]), W, params["halves"])[0],
            LD.force_features(fz[end:end + 1], fx[end:end + 1], fy[end:end + 1], params)[0],
            LD.memory_features(heads, params, now)[-1]]))
        s += block.n_bins
    return np.array(out)


def _check(model, units, stream, est=None):
    net, meta = model
    est = est or loop.LoopSlipEstimator(net, meta, units, stream[0][0].dt)
    got_x, got = [], []
    for block, taxels in stream:
        got.append(est.update(block, taxels))
        got_x.append(est.inputs.copy())
    want_x = _reference(est.params, units, stream)
    np.testing.assert_array_equal(np.array(got_x), want_x)       # bit for bit
    want = net.predict(want_x)                                    # the torch forward
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    return np.array(got)


def _generated(per, samples=3000, seed=0):
    rows = cols = 19
    pop = AfferentPopulation(rows, cols, dt=1e-3, seed=seed)
    z, x, y = stimulus(rows, cols, samples, seed=seed)
    stream = []
    for s in range(0, samples - per + 1, per):
        sl = slice(s, s + per)
        stream.append((pop.process(z[sl], x[sl], y[sl], t0=s * 1e-3),
                       TaxelBlock("thumb", s, s * 1e-3, 1e-3, 1e-3, z[sl], x[sl], y[sl])))
    return UnitTable.from_units(pop.units), stream


@pytest.mark.parametrize("per", [1, 7, 10, 30])
def test_fast_inputs_are_the_datasets_on_generated_blocks(model, monkeypatch, per):
    """Every taxel pressed and loaded (the benchmark's worst case); any block size.

    Small spare rows make the spike and memory buffers compact every few blocks.
    """
    monkeypatch.setattr(loop.LoopSlipEstimator, "_SPARE", 3)
    units, stream = _generated(per, samples=1200 if per == 1 else 3000)
    shares = _check(model, units, stream)
    assert np.ptp(shares) > 0.5                   # press, hold and release are in it


def test_fast_inputs_with_the_default_buffers_and_after_a_reset(model):
    units, stream = _generated(10, samples=4000, seed=1)   # 400 ticks: both buffers compact
    net, meta = model
    est = loop.LoopSlipEstimator(net, meta, units, 1e-3)
    first = _check(model, units, stream[:150], est)
    est.reset()
    again = _check(model, units, stream[:150], est)       # a reset forgets everything
    np.testing.assert_array_equal(first, again)
    est.reset()
    _check(model, units, stream, est)


def _recorded(digit):
    from dexgrip_ros import msgconv
    from dexgrip_ros.bags.reader import open_bag

    taxels, spikes = {}, {}
    with open_bag(BAG) as bag:
        for topic, _log, msg in bag.decoded([f"/tactile/{digit}/taxels",
                                             f"/tactile/{digit}/spikes"]):
            if topic.endswith("taxels"):
                t = msgconv.taxels_from_msg(msg)
                taxels[round(t.stamp * 1e9)] = t
            else:
                _d, units, block = msgconv.spikes_from_msg(msg)
                spikes[round(block.t0 * 1e9)] = block
    keys = sorted(set(taxels) & set(spikes))
    return units, [(spikes[k], taxels[k]) for k in keys]


@pytest.mark.parametrize("digit", ["thumb", "finger"])
def test_fast_inputs_are_the_datasets_on_a_recorded_lift(model, digit):
    """The scripted lift's streams as estimator_node decodes them (uint32 indices)."""
    units, stream = _recorded(digit)
    assert len(stream) == 250 and stream[0][0].bin_index.dtype == np.uint32
    shares = _check(model, units, stream)
    # the stream spans a range of estimates (the lift has no grip drop: the committed
    # models' largest estimates on it are 0.25-0.34, 0.28 / 0.25 with the model of
    # 2026-12-22's two-face and tapered lifts)
    assert shares.max() > 0.2 and shares.min() < 0.1


def test_a_spike_outside_its_block_is_refused_and_changes_nothing(model):
    net, meta = model
    units, stream = _generated(10, samples=300)
    a = loop.LoopSlipEstimator(net, meta, units, 1e-3)
    b = loop.LoopSlipEstimator(net, meta, units, 1e-3)
    for block, taxels in stream[:10]:
        a.update(block, taxels)
        b.update(block, taxels)
    block, taxels = stream[10]
    n = units.unit_class.size
    for unit, bin_ in ((n, 0), (0, block.n_bins)):
        bad = SpikeBlock(np.array([unit], np.int32), np.array([bin_], np.int32),
                         block.n_bins, n, block.t0, block.dt)
        with pytest.raises(UserError, match="spike indices out of range"):
            a.update(bad, taxels)
    for block, taxels in stream[10:]:
        assert a.update(block, taxels) == b.update(block, taxels)
    np.testing.assert_array_equal(a.inputs, b.inputs)


def test_frame_sums_round_as_numpys_pairwise_sum():
    """Float64 data of mixed magnitudes, where the order of the additions shows."""
    from dexgrip_ros.estimation.loopkernel import _pairwise_sum

    rng = np.random.default_rng(3)
    for n in [*range(1, 300), 361, 1000, 1031, 4099]:
        a = rng.normal(size=n) * 10.0 ** rng.uniform(-12, 3, n)
        assert _pairwise_sum(a, n) == a.sum(), n


def test_frame_features_at_exact_ties_and_edges(model):
    """Ratios exactly at a share level of the largest, no contact, pulling taxels."""
    net, meta = model
    rows, cols = 3, 4
    pop = AfferentPopulation(rows, cols, dt=1e-3, seed=0)
    units = UnitTable.from_units(pop.units)
    est = loop.LoopSlipEstimator(net, meta, units, 1e-3)
    params = est.params
    z = np.zeros((1, rows, cols), np.float32)
    frames = []
    p, qx, qy = z.copy(), z.copy(), z.copy()
    p[0] = 1.0
    qx[0, 0, 0] = 1.25             # the largest ratio, 1.25 ...
    qx[0, 0, 1] = 1.0              # ... and 0.8 x 1.25 == 1.0 exactly: a tie at level 0.8
    qx[0, 1, :] = 0.75             # 0.6 x 1.25 == 0.75: ties at level 0.6
    qy[0, 2, 0] = -1.0
    frames.append((p, qx, qy))
    frames.append((z, z, z))                                   # no contact at all
    neg = p.copy()
    neg[0, 0, :2] = -0.5                                       # pulling taxels
    frames.append((neg, qx, qy))
    assert 0.8 * 1.25 == 1.0 and 0.6 * 1.25 == 0.75
    for fz, fx, fy in frames:
        empty = SpikeBlock(np.zeros(0, np.int32), np.zeros(0, np.int32), 1,
                           units.unit_class.size, 0.0, 1e-3)
        est.update(empty, TaxelBlock("thumb", 0, 0.0, 1e-3, 1e-3, fz, fx, fy))
        n_win = params["halves"] * LD.n_channels(params)
        got = est.inputs[n_win:n_win + 5 + len(params["ratio_levels"])]
        np.testing.assert_array_equal(got, LD.force_features(fz, fx, fy, params)[0])
