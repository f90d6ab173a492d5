"""The estimation core of estimator_node: both digits' streams in, per-tick estimates out."""

import numpy as np
import pytest

from dexgrip_ros.afferents.model import AfferentPopulation
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.estimates import FrictionEstimate, SlipEstimate
from dexgrip_ros.core.sensing import TaxelBlock, UnitTable
from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import loop
from dexgrip_ros.estimation import loopdata as LD
from dexgrip_ros.estimation.loop import LoopSlipEstimator
from dexgrip_ros.estimation.online import OnlineEstimators

N = 10   # samples per tick


@pytest.fixture(scope="module")
def lift():
    """A short scripted lift with a grip drop: per tick and digit (taxels, units, spikes)."""
    params = LD.default_params()
    params.update(duration_s=1.25, drop_start_s=[1.0, 1.02], drop_p=[0.0, 0.0, 1.0])
    cond = LD.trial_conditions(params, 5)
    forces, _flags, _ts, dt, cfg = LD.simulate(cond, params["duration_s"],
                                               params["sensor_noise_n"])
    ticks = forces.shape[0] // N
    out = {d: [] for d in DIGITS}
    for j, d in enumerate(DIGITS):
        pop = AfferentPopulation(cfg.rows, cfg.cols, pitch_m=cfg.pitch_m, dt=dt, seed=j)
        units = UnitTable.from_units(pop.units)
        for k in range(ticks):
            sl = slice(k * N, (k + 1) * N)
            fz, fx, fy = (forces[sl, c, j].reshape(N, cfg.rows, cfg.cols) for c in range(3))
            taxels = TaxelBlock(d, k, k * N * dt, cfg.pitch_m, dt, fz, fx, fy)
            out[d].append((taxels, units, pop.process(fz, fx, fy, t0=taxels.stamp)))
    return out, ticks


def _run(lift, order):
    data, ticks = lift
    core = OnlineEstimators(friction_model=False)
    got = []
    for k in range(ticks):
        items = [(d, kind) for d in DIGITS for kind in ("taxels", "spikes")]
        for d, kind in order(k, items):
            taxels, units, spikes = data[d][k]
            got += core.add_taxels(taxels) if kind == "taxels" else \
                core.add_spikes(d, units, spikes)
    return got


def test_slip_every_tick_and_digit_equals_the_loop_estimator(lift):
    data, ticks = lift
    got = _run(lift, lambda k, items: items)
    assert all(isinstance(e, SlipEstimate) for e in got)
    for d in DIGITS:
        mine = [e for e in got if e.digit == d]
        assert [e.tick for e in mine] == list(range(ticks))
        est = LoopSlipEstimator.from_file(None, data[d][0][1])
        want, onsets = [], []
        for taxels, _units, spikes in data[d]:
            share = est.update(spikes, taxels)
            contact = int(np.count_nonzero(taxels.normal_n[-1] > est.params["contact_n"]))
            want.append(share if contact else 0.0)
            onsets.append(bool(est.onset and contact))
        np.testing.assert_allclose([e.share for e in mine], want, atol=1e-12)
        assert mine[-1].stamp == pytest.approx((ticks * N - 1) * 1e-3)
        assert max(want) > 0.3 and min(want) == 0.0        # the gross slip and the approach
        # onset: the slip alarm's start by the estimator's own rule (loop.alarm_series)
        assert [e.onset for e in mine] == onsets and any(onsets)
        alarm = loop.alarm_series(np.asarray(want), est.threshold)
        assert any(onsets) == bool(alarm.any())


def test_any_arrival_order_gives_the_same_estimates(lift):
    base = _run(lift, lambda k, items: items)
    rng = np.random.default_rng(0)
    shuffled = _run(lift, lambda k, items: [items[i] for i in rng.permutation(len(items))])
    key = lambda e: (e.tick, e.digit)   # noqa: E731
    assert sorted(base, key=key) == sorted(shuffled, key=key)
    # spikes before their taxels (the afferent node can beat the simulator's other stream)
    early = _run(lift, lambda k, items: [i for i in items if i[1] == "spikes"]
                 + [i for i in items if i[1] == "taxels"])
    assert sorted(early, key=key) == sorted(base, key=key)


def test_a_digit_waits_for_the_other_digits_taxels_then_catches_up(lift):
    data, _ = lift
    core = OnlineEstimators(friction_model=False)
    th, uh, sh = data["thumb"][0]
    assert core.add_taxels(th) == [] and core.add_spikes("thumb", uh, sh) == []
    tf, uf, sf = data["finger"][0]
    out = core.add_taxels(tf)
    assert [(e.digit, e.tick) for e in out] == [("thumb", 0)]
    assert [(e.digit, e.tick) for e in core.add_spikes("finger", uf, sf)] == [("finger", 0)]


def test_bad_streams_are_refused_in_one_line(lift):
    data, _ = lift
    core = OnlineEstimators(friction_model=False)
    for d in DIGITS:
        taxels, units, spikes = data[d][0]
        core.add_taxels(taxels)
        core.add_spikes(d, units, spikes)
    with pytest.raises(UserError, match="after tick 0"):
        core.add_taxels(data["thumb"][0][0])                 # a tick again
    other = UnitTable(np.zeros(5, np.uint8), np.zeros(5), np.zeros(5))
    with pytest.raises(UserError, match="unit table changed"):
        core.add_spikes("thumb", other, data["thumb"][1][2])
    with pytest.raises(UserError, match="unknown digit"):
        core.add_spikes("toe", data["thumb"][1][1], data["thumb"][1][2])
    with pytest.raises(UserError, match="threshold"):
        OnlineEstimators(friction_model=False, threshold=1.5)
    core.reset()                                              # a new scene starts at tick 0
    assert [e.tick for e in core.add_taxels(data["thumb"][0][0])] == []


def test_a_unit_table_the_model_cannot_read_is_refused():
    core = OnlineEstimators(friction_model=False)
    units = UnitTable(np.full(3, 7 % 4, np.uint8), np.zeros(3), np.zeros(3))
    z = np.zeros((N, 1, 3), np.float32)
    for d in DIGITS:
        core.add_taxels(TaxelBlock(d, 0, 0.0, 1e-3, 1e-3, z, z, z))
    from dexgrip_ros.afferents.model import SpikeBlock

    block = SpikeBlock(np.zeros(0, np.int64), np.zeros(0, np.int64), N, 4, 0.0, 1e-3)
    with pytest.raises(UserError):
        core.add_spikes("thumb", units, block)     # 3 units in the table, 4 in the block


def test_estimates_validate_their_values():
    with pytest.raises(UserError, match="share"):
        SlipEstimate("thumb", 0, 0.0, float("nan"), 0, False)
    with pytest.raises(UserError, match="mu"):
        FrictionEstimate("finger", 3, 0.1, -0.2)
    with pytest.raises(UserError, match="digit"):
        FrictionEstimate("toe", 3, 0.1, 0.5)


def test_friction_once_per_grasp_at_the_windows_end_as_the_grasp_estimator_reads_it():
    """A preload in the world (control/preload.py) through the core: one mu per digit."""
    from dexgrip_ros.control.preload import Preload
    from dexgrip_ros.core.command import GripCommand
    from dexgrip_ros.estimation import graspdata as GD
    from dexgrip_ros.estimation.grasp import GraspFrictionEstimator
    from dexgrip_ros.sim.world import GripperWorld

    params = GD.default_params()
    cond = {"k": 0, "mu_thumb": 0.35, "mu_finger": 0.95, "mu_dynamic_thumb": 0.3,
            "mu_dynamic_finger": 0.8, "mass_kg": 0.3, "size": 0, "angle_deg": 0.0,
            "seed": 123457}
    core = OnlineEstimators()
    assert core.friction_enabled
    pre = Preload()
    pops, got, window = {}, [], {d: [] for d in DIGITS}
    with GripperWorld(seed=1) as world:
        world.reset(GD.spec_of(cond, params))
        cfg = world.skin_cfg
        pops = {d: AfferentPopulation(cfg.rows, cfg.cols, pitch_m=cfg.pitch_m, dt=world.dt,
                                      seed=7 + j) for j, d in enumerate(DIGITS)}
        units = {d: UnitTable.from_units(p.units) for d, p in pops.items()}
        grip = pre.first_command()
        for k in range(60):
            first = world.t + world.dt
            steps = [world.step(GripCommand(grip_force_n=grip)).taxel_forces for _ in range(N)]
            f = np.stack(steps)
            blocks = {d: TaxelBlock(d, k, first, cfg.pitch_m, world.dt,
                                    *(f[:, c, j].reshape(N, cfg.rows, cfg.cols)
                                      for c in range(3))) for j, d in enumerate(DIGITS)}
            for d in DIGITS:
                spikes = pops[d].process(blocks[d].normal_n, blocks[d].shear_x_n,
                                         blocks[d].shear_y_n, t0=first)
                if pre.window and pre.window[0] <= k <= pre.window[1]:
                    window[d].append(spikes)
                got += core.add_taxels(blocks[d]) + core.add_spikes(d, units[d], spikes)
            if not pre.finished:
                grip = pre.update(k, blocks)
    fric = [e for e in got if isinstance(e, FrictionEstimate)]
    assert [(e.digit, e.tick) for e in fric] == [(d, pre.window[1]) for d in DIGITS]
    for e in fric:
        est = GraspFrictionEstimator.from_file(None, units[e.digit])
        assert e.mu == pytest.approx(est.estimate(window[e.digit]), abs=1e-12)
        assert e.mu == pytest.approx(cond[f"mu_{e.digit}"], abs=0.15)
    slips = [e for e in got if isinstance(e, SlipEstimate)]
    assert len(slips) == 2 * 60


def test_every_network_was_trained_on_the_graphs_tactile_sensor():
    from dexgrip_ros.estimation import graspdata
    from dexgrip_ros.sim.skin import SENSOR_NOISE_N

    assert LD.default_params()["sensor_noise_n"] == SENSOR_NOISE_N
    assert graspdata.default_params()["sensor_noise_n"] == SENSOR_NOISE_N
    import json

    from dexgrip_ros.estimation.pipeline import models_dir

    for name in ("slip-loop", "friction-grasp"):     # the committed models' own datasets
        metrics = json.loads((models_dir() / f"{name}.metrics.json").read_text())
        assert metrics["dataset"]["params"]["sensor_noise_n"] == SENSOR_NOISE_N, name


def test_a_lost_message_costs_its_own_tick_only(lift):
    """Streams are reliable and in order: a later message proves an earlier one lost."""
    data, ticks = lift
    core = OnlineEstimators(friction_model=False)
    got = []
    for k in range(12):
        for d in DIGITS:
            taxels, units, spikes = data[d][k]
            if not (d == "thumb" and k == 3):            # thumb spikes of tick 3 lost
                got += core.add_spikes(d, units, spikes)
            if not (d == "finger" and k == 5):           # finger taxels of tick 5 lost
                got += core.add_taxels(taxels)
    thumb = [e.tick for e in got if e.digit == "thumb"]
    finger = [e.tick for e in got if e.digit == "finger"]
    assert thumb == [k for k in range(12) if k != 3]
    assert finger == [k for k in range(12) if k != 5]
    assert core.lost == 3          # thumb's tick 3, finger's tick 5, the window's tick 5


def test_spikes_of_a_tick_already_given_up_are_lost_not_fatal(lift):
    """Spikes that come after their tick was dropped as stale (the streams fell behind by
    more than MAX_PENDING_TICKS; here the finger's taxels stop at tick 10 and every spike
    comes late) found a fresh tick without taxels and raised KeyError in estimator_node's
    callback; they are counted lost and the streams go on."""
    from dexgrip_ros.estimation.online import MAX_PENDING_TICKS

    data, ticks = lift
    core = OnlineEstimators(friction_model=False)
    late = MAX_PENDING_TICKS + 15
    for k in range(late):                       # the taxels run ahead of the spikes
        for d in DIGITS:
            if d == "thumb" or k < 10:
                assert core.add_taxels(data[d][k][0]) == []
    got = []
    for k in range(late):                       # then the spikes, the oldest too late
        for d in DIGITS:
            taxels, units, spikes = data[d][k]
            got += core.add_spikes(d, units, spikes)
    lost = core.lost
    for k in range(late, late + 3):             # and the streams in step again
        for d in DIGITS:
            taxels, units, spikes = data[d][k]
            got += core.add_taxels(taxels)
            got += core.add_spikes(d, units, spikes)
    assert lost > 0
    assert [e.tick for e in got if e.digit == "finger"][-3:] == [late, late + 1, late + 2]
    assert [e.tick for e in got if e.digit == "thumb"][-3:] == [late, late + 1, late + 2]
