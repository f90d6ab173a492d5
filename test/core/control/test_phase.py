"""The phase controller's state machine on synthetic observations (no simulator).

A toy plant stands in for the hand: the pads touch after a few ticks, the measured
load follows the commanded load until it exceeds the weight (then the object rides
with the digits and the measured load stays at the weight), and the table takes
the load once the arm has come back down.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dexgrip_ros.afferents.model import SpikeBlock
from dexgrip_ros.control.api import (
    ABORTED,
    NOT_LIFTED,
    REJECTED,
    RELEASED,
    DigitSense,
    LiftGoal,
    MemoryPrior,
    Observation,
)
from dexgrip_ros.control.phase import (
    HOLD,
    LOADING,
    PHASES,
    PhaseController,
    PhaseParams,
    mindlin_share,
    mindlin_utilisation,
    shape_ratio,
)
from dexgrip_ros.control.preload import PreloadParams
from dexgrip_ros.core.constants import DIGITS, GRAVITY_MPS2
from dexgrip_ros.core.sensing import ObjectPercept, TaxelBlock

from .toyplant import NO_SPIKES, PERCEPT, TOUCH_SPIKES, UNITS, pad_wrench


class ToyPlant:
    """Contact after ``touch_tick``; the object rides with the digits above ``weight``."""

    def __init__(self, weight_n: float = 2.0, touch_tick: int = 3, lifts: bool = True):
        self.w = weight_n
        self.touch = touch_tick
        self.lifts = lifts
        self.z_hand = 0.0
        self.lifted = False
        self.share = {d: 0.0 for d in DIGITS}

    def observe(self, tick: int, cmd) -> Observation:
        self.z_hand += cmd.arm_velocity_mps[2] * 0.01
        total = cmd.load_force_thumb_n + cmd.load_force_finger_n
        if self.lifts and total > self.w:
            self.lifted = True
        if self.lifted and self.z_hand <= 1e-4 and cmd.arm_velocity_mps[2] < 0:
            self.lifted = False            # back on the table: it takes the weight
            self.w = 0.3 * self.w
        load = min(total, self.w) if self.lifts or total <= self.w else total
        touching = tick >= self.touch and cmd.grip_force_n > 0.01
        fn = cmd.grip_force_n if touching else 0.0
        digits = {}
        for d in DIGITS:
            normal = np.zeros((10, 2, 2), np.float32)
            normal[:, 0, 0] = fn
            block = TaxelBlock(d, tick, tick * 0.01, 1e-3, 1e-3, normal, normal * 0, normal * 0)
            # the grip along the grip axis (y) and half the load; the moment puts the
            # contact at the pad's centre height (no roll)
            wrench = pad_wrench(d, fn, load / 2)
            digits[d] = DigitSense(block, UNITS, TOUCH_SPIKES if touching else NO_SPIKES,
                                   wrench, self.share[d],
                                   self.share[d] >= 0.1)
        return Observation(tick, (tick + 1) * 0.01, digits)


def run(ctl: PhaseController, plant: ToyPlant, goal: LiftGoal | None = None,
        prior: MemoryPrior | None = None, friction: dict | None = None, hook=None,
        max_ticks: int = 2000):
    cmd = ctl.start(goal or LiftGoal(target_height_m=0.02, hold_duration_s=0.5), PERCEPT,
                    prior or MemoryPrior())
    outs = []
    window_end = None
    for k in range(max_ticks):
        if ctl.done:
            break
        obs = plant.observe(k, cmd)
        if friction and ctl.preload.window is not None and window_end is None:
            window_end = ctl.preload.window[1]
        if friction and k == window_end:
            obs = Observation(obs.tick, obs.t, obs.digits, dict(friction))
        if hook:
            hook(k, ctl, plant)
        out = ctl.step(obs)
        outs.append(out)
        cmd = out.command
    return outs


def test_every_phase_in_order_and_released():
    ctl = PhaseController()
    outs = run(ctl, ToyPlant(weight_n=2.0))
    seen = []
    for o in outs:
        if not seen or seen[-1] != o.phase:
            seen.append(o.phase)
    assert seen == list(PHASES[1:])          # approach ... done, each once, in order
    rep = ctl.report()
    assert rep.outcome == RELEASED and rep.lifted and rep.released
    # the weight is measured from the hold's load, the density from it
    assert rep.estimated_weight_n == pytest.approx(2.0, rel=0.02)
    vol = float(np.prod(PERCEPT.size_m))
    assert rep.memory["density_kg_m3"] == pytest.approx(2.0 / GRAVITY_MPS2 / vol, rel=0.02)
    assert rep.last_object["visual_id"] == "box"
    # release: the last commands open the hand, the loads go to zero first
    assert outs[-1].command.grip_force_n == 0.0
    assert outs[-1].command.load_force_thumb_n == 0.0


def test_heavier_than_expected_probes_with_bursts():
    ctl = PhaseController()
    run(ctl, ToyPlant(weight_n=6.0))          # the low density expects ~0.5 N
    rep = ctl.report()
    assert rep.outcome == RELEASED
    assert rep.metrics["bursts"] >= 5
    assert rep.metrics["weight_source"] == "low density"


def test_unliftable_object_gives_up_and_releases():
    p = PhaseParams(loading_timeout_s=1.0)
    ctl = PhaseController(p)
    run(ctl, ToyPlant(weight_n=500.0))
    rep = ctl.report()
    assert rep.outcome == NOT_LIFTED and not rep.lifted
    assert "lift-off" in rep.reason


def test_ratio_fuses_estimate_and_memory_and_adapts_to_shape():
    p = PhaseParams()
    ctl = PhaseController(p)
    prior = MemoryPrior(force_ratio=1.5, density_kg_m3=1000.0)
    outs = run(ctl, ToyPlant(), prior=prior, friction={"thumb": 0.5, "finger": 1.0})
    rep = ctl.report()
    assert rep.metrics["friction_source"] == "fused"
    assert rep.metrics["weight_source"] == "memory density"
    load = [o for o in outs if o.phase == LOADING][-1]
    want = [(1 + p.safety_margin) * (p.k_ann * (1 / mu) + (1 - p.k_ann) * 1.5)
            for mu in (0.5, 1.0)]
    assert load.force_ratio == pytest.approx(tuple(want))
    # shape adaptation (thesis §4.4): flat faces keep SR, a face narrowing upwards needs
    # more grip, one that cannot carry load takes the cap
    assert shape_ratio(2.0, 0.0, 20.0) == pytest.approx(2.0)
    a = math.radians(10)
    assert shape_ratio(2.0, a, 20.0) == pytest.approx(
        (2 * math.cos(a) + math.sin(a)) / (math.cos(a) - 2 * math.sin(a)))
    assert shape_ratio(2.0, -a, 20.0) < 2.0
    assert shape_ratio(5.0, math.radians(20), 20.0) == 20.0



class ImpairedSpikesPlant(ToyPlant):
    """The toy plant's spike stream ``lag`` ticks late (none before) and/or a class silent."""

    def __init__(self, lag: int = 0, silence: tuple[int, ...] = (), **kw):
        super().__init__(**kw)
        self.lag, self.silence, self.line = lag, silence, []

    def observe(self, tick: int, cmd) -> Observation:
        obs = super().observe(tick, cmd)
        self.line.append({d: s.spikes for d, s in obs.digits.items()})
        late = self.line[-1 - self.lag] if len(self.line) > self.lag else None
        digits = {}
        for d, s in obs.digits.items():
            b = late[d] if late else NO_SPIKES
            keep = ~np.isin(UNITS.unit_class[b.unit_index], self.silence)
            b = SpikeBlock(b.unit_index[keep], b.bin_index[keep], 10, 4, b.t0, b.dt)
            digits[d] = DigitSense(s.taxels, s.units, b, s.wrench, s.slip_share, s.slip_onset)
        return Observation(obs.tick, obs.t, digits, obs.friction)


@pytest.mark.parametrize("lag, silence, fault", [(2, (), "spikes 2 ticks behind"),
                                                 (0, (0,), "FA_I silent")])
def test_a_late_or_incomplete_spike_stream_is_not_trusted_for_friction_or_the_margin(
        lag, silence, fault):
    """The estimators answer wrongly on a late or incomplete stream (docs/CONTROL.md): the
    friction estimate is not used (the impaired prior instead, no cap from it) and the
    steady hold keeps the full safety margin instead of searching below it."""
    p = PhaseParams()
    goal = LiftGoal(target_height_m=0.02, hold_duration_s=1.5)
    fr = {"thumb": 1.0, "finger": 1.0}     # what the estimator reads on such a stream

    def hold_margins(ctl, plant):
        outs = run(ctl, plant, goal=goal, friction=fr)
        return outs, [o.force_ratio[0] for o in outs if o.phase == HOLD]

    ok = PhaseController(p)
    outs, ratios = hold_margins(ok, ToyPlant())
    assert ok.report().metrics["friction_source"] == "estimate"
    assert ok.report().metrics["sensing_faults"] == []
    assert min(ratios) < 0.95 * (1 + p.safety_margin) * 1.0      # the margin search ran

    bad = PhaseController(p)
    outs, ratios = hold_margins(bad, ImpairedSpikesPlant(lag, silence))
    rep = bad.report()
    assert rep.outcome == RELEASED
    assert rep.metrics["friction_source"] == "prior" and rep.metrics["estimate_ignored"]
    assert rep.metrics["afferent_lag_ticks"] == lag
    assert any(fault in f for f in rep.metrics["sensing_faults"])
    # the whole hold at the full margin on the impaired prior's ratio
    want = (1 + p.safety_margin) / p.impaired_prior_mu
    assert ratios and all(r == pytest.approx(want) for r in ratios)
    # the guessed friction is no measurement: memory is not told it (the intact lift is)
    assert ok.report().memory is not None and ok.report().last_object is not None
    assert rep.memory is None and rep.last_object is None
    # and an impaired stream's (zeroed) share is not reported as a hold reading
    assert ok.report().metrics["hold_share_median"] is not None
    assert rep.metrics["hold_share_median"] is None



def test_an_impaired_stream_s_slip_share_corrects_nothing_once_lifted():
    """On a late stream the estimate reading slip in the hold is no evidence (it false-alarms
    on still objects, docs/CONTROL.md): no correction; on an aligned one it corrects."""
    def slipping_in_hold(k, ctl, plant):
        for d in DIGITS:
            plant.share[d] = 1.0 if ctl.phase == HOLD else 0.0

    for plant, corrected in ((ToyPlant(), True), (ImpairedSpikesPlant(lag=2), False)):
        ctl = PhaseController()
        run(ctl, plant, hook=slipping_in_hold)
        assert ctl.report().outcome == RELEASED
        assert (ctl.report().metrics["slip_corrections_hold"] > 0) is corrected


def test_memory_that_disagrees_with_the_estimate_is_not_fused():
    # a look-alike (same visual id) of another friction: the last object's ratio 8
    # (mu 0.125) against this object's estimate mu 1.0 -> the estimate alone
    p = PhaseParams()
    ctl = PhaseController(p)
    prior = MemoryPrior(last_visual_id="box", last_force_ratio=(8.0, 8.0), last_weight_n=2.0)
    outs = run(ctl, ToyPlant(), prior=prior, friction={"thumb": 1.0, "finger": 1.0})
    rep = ctl.report()
    assert rep.metrics["memory_ignored"] and rep.metrics["friction_source"] == "estimate"
    load = [o for o in outs if o.phase == LOADING][-1]
    assert load.force_ratio == pytest.approx(((1 + p.safety_margin) * 1.0,) * 2)


def test_slip_corrections_never_ratchet_past_the_estimates_cap():
    # a stuck slip alarm in the hold: every refractory period a correction; the ratio
    # stops at ratio_cap_factor x 1/mu_estimate, and memory gets no more than that
    peak = [0.0, 0.0]

    def hook(k, ctl, plant):
        plant.share["thumb"] = 0.95 if ctl.phase == HOLD else 0.0
        if ctl.phase not in ("approach", "preload"):         # after the fusion
            for j in range(2):
                peak[j] = max(peak[j], ctl.dig[j].ratio_slip)

    p = PhaseParams()
    ctl = PhaseController(p)
    run(ctl, ToyPlant(weight_n=2.0), goal=LiftGoal(0.02, 2.0), hook=hook,
        friction={"thumb": 0.5, "finger": 0.5})
    rep = ctl.report()
    assert rep.metrics["slip_corrections"] == [rep.metrics["slip_corrections"][0], 0]
    assert rep.metrics["slip_corrections"][0] >= 5
    cap = p.ratio_cap_factor / 0.5
    assert peak[0] == pytest.approx(cap)
    assert rep.memory["force_ratio"] <= cap + 1e-9
    assert peak[1] == pytest.approx(1 / 0.5)


def test_no_estimate_no_memory_uses_the_conservative_prior():
    ctl = PhaseController()
    run(ctl, ToyPlant())
    rep = ctl.report()
    assert rep.metrics["friction_source"] == "prior"
    assert rep.friction[0] == pytest.approx(PhaseParams().prior_mu)


def test_slip_in_hold_raises_only_the_slipping_digits_ratio():
    state = {}

    def hook(k, ctl, plant):
        if ctl.phase == HOLD:
            n = state.setdefault("hold", 0)
            state["hold"] = n + 1
            if n == 35:
                state["before"] = [d.ratio_slip for d in ctl.dig]
                state["grip"] = ctl.grip
            # the whole contact slides: beyond the annulus of the held margin (~0.7)
            plant.share["thumb"] = 1.0 if 40 <= n < 44 else 0.0
            if n == 60:
                state["after"] = [d.ratio_slip for d in ctl.dig]
                state["grip_after"] = ctl.grip

    ctl = PhaseController()
    run(ctl, ToyPlant(weight_n=2.0), goal=LiftGoal(0.02, 1.0), hook=hook)
    b, a = state["before"], state["after"]
    assert a[0] > b[0] * 1.05 and a[1] == b[1]
    assert state["grip_after"] > state["grip"]
    rep = ctl.report()
    assert rep.metrics["slip_corrections"] == [1, 0]
    assert rep.outcome == RELEASED


def test_the_held_margins_own_annulus_is_no_slip():
    """A share within the stick zone's error band around the margin's own annulus
    (Cattaneo-Mindlin: 0.70 at a margin of 0.2) is held, not corrected; the same share
    where the margin explains less of it (the grip well above the slip) is a slip."""
    def hook(k, ctl, plant):
        if ctl.phase == HOLD:
            plant.share["thumb"] = plant.share["finger"] = 0.88

    p = PhaseParams(hold_margin_decay_s=0.0)      # the margin stays at safety_margin
    ctl = PhaseController(p)
    run(ctl, ToyPlant(weight_n=2.0), goal=LiftGoal(0.02, 1.5), hook=hook,
        friction={"thumb": 0.5, "finger": 0.5})
    assert ctl.report().metrics["slip_corrections"] == [0, 0]
    assert ctl.report().metrics["hold_share_median"][1] == pytest.approx(
        mindlin_share(1 / (1 + p.safety_margin)), abs=0.03)
    # (0.88 - 0.70) / 0.30 = 0.6 of the stick zone: below slip_threshold 0.75. A safety
    # margin of 1 (u = 0.5) explains a share of 0.37 only: (0.88 - 0.37) / 0.63 = 0.81
    ctl = PhaseController(PhaseParams(hold_margin_decay_s=0.0, safety_margin=1.0))
    run(ctl, ToyPlant(weight_n=2.0), goal=LiftGoal(0.02, 1.5), hook=hook,
        friction={"thumb": 0.5, "finger": 0.5})
    assert min(ctl.report().metrics["slip_corrections"]) >= 1


def test_the_controllers_own_falling_grip_explains_its_pads_slide():
    """After a correction the grip relaxes (falls) and the estimate reads 0.93: the pad's
    un-flattening under the controller's own falling grip (slip_fall_share), no slip; with
    the efference copy off (slip_fall_share 0) the same reading is a second correction."""
    def run_with(p):
        seen = {"fall": []}

        def hook(k, ctl, plant):
            if ctl.phase == HOLD:
                n = seen.setdefault("n", 0)
                seen["n"] = n + 1
                h = ctl.grip_hist[-(p.gate_ticks + 1):]
                fell = len(h) > 1 and h[0] - h[-1] > p.slip_fall_rate_nps * p.tick_s * \
                    (len(h) - 1)
                if n > 50 and fell:
                    seen["fall"].append(n)
                share = 1.0 if 40 <= n < 44 else (0.93 if n > 50 and fell else 0.0)
                plant.share["thumb"] = share

        ctl = PhaseController(p)
        run(ctl, ToyPlant(weight_n=4.0), goal=LiftGoal(0.02, 1.5), hook=hook,
            friction={"thumb": 0.5, "finger": 0.5})
        return ctl.report().metrics["slip_corrections"], seen["fall"]

    p = PhaseParams()
    corr, fall = run_with(p)
    assert len(fall) >= 3                      # the relaxing grip fell for a while
    assert corr == [1, 0]
    corr_off, _ = run_with(PhaseParams(slip_fall_share=0.0))
    assert corr_off[0] >= 2


def test_a_sensed_roll_leaves_no_share_explained():
    """Once the object was sensed rolling in the grasp (a slide), the slip is the roll's:
    a share the margin would explain (0.85 at 0.2: half its stick zone) is corrected."""
    def run_with(roll):
        def hook(k, ctl, plant):
            if ctl.phase == HOLD:
                n = getattr(ctl, "_n", 0)
                ctl._n = n + 1
                if roll and n >= 30:
                    ctl.slide_engaged = True
                plant.share["thumb"] = 0.85 if 40 <= n < 44 else 0.0

        ctl = PhaseController(PhaseParams(hold_margin_decay_s=0.0))
        run(ctl, ToyPlant(weight_n=2.0), goal=LiftGoal(0.02, 1.0), hook=hook,
            friction={"thumb": 0.5, "finger": 0.5})
        return ctl.report().metrics["slip_corrections"]

    assert run_with(False) == [0, 0]
    assert run_with(True) == [1, 0]


def test_mindlin_share_and_its_inverse():
    # a margin m is a share of 1 - (m / (1 + m))^(2/3): 0.80 at 0.1, 0.57 at 0.4
    assert mindlin_share(1 / 1.1) == pytest.approx(0.80, abs=0.005)
    assert mindlin_share(1 / 1.4) == pytest.approx(0.57, abs=0.005)
    assert mindlin_share(0.0) == 0.0 and mindlin_share(1.5) == 1.0
    for u in (0.1, 0.5, 0.83, 0.99):
        assert mindlin_utilisation(mindlin_share(u)) == pytest.approx(u)


def test_one_tick_false_alarm_is_not_a_slip():
    def hook(k, ctl, plant):
        plant.share["finger"] = 0.5 if ctl.phase == HOLD and k % 15 == 0 else 0.0

    ctl = PhaseController()
    run(ctl, ToyPlant(), goal=LiftGoal(0.02, 1.0), hook=hook)
    assert ctl.report().metrics["slip_corrections"] == [0, 0]


def test_abort_keeps_the_grip_and_stops_the_arm():
    ctl = PhaseController()
    plant = ToyPlant()
    cmd = ctl.start(LiftGoal(0.02, 1.0), PERCEPT, MemoryPrior())
    for k in range(1000):
        out = ctl.step(plant.observe(k, cmd))
        cmd = out.command
        if out.phase == HOLD:
            break
    held = cmd.grip_force_n
    safe = ctl.abort("spike stream stalled for 0.2 s")
    assert ctl.done and ctl.report().outcome == ABORTED
    assert "stalled" in ctl.report().reason
    assert safe.grip_force_n >= held > 0.0
    assert safe.arm_velocity_mps == (0.0, 0.0, 0.0)
    assert safe.load_force_thumb_n == cmd.load_force_thumb_n


@pytest.mark.parametrize("goal", [LiftGoal(target_height_m=-0.01), LiftGoal(float("nan")),
                                  LiftGoal(destination_m=(0.5, 0.0))])
def test_rejected_goal_never_closes_the_hand(goal):
    ctl = PhaseController()
    cmd = ctl.start(goal, PERCEPT, MemoryPrior())
    assert ctl.done and cmd.grip_force_n == 0.0
    rep = ctl.report()
    assert rep.outcome == REJECTED and rep.reason


def test_no_contact_fails_the_preload():
    ctl = PhaseController(preload=PreloadParams(timeout_s=0.2))
    run(ctl, ToyPlant(touch_tick=10_000))
    assert ctl.report().outcome == NOT_LIFTED
    assert "contact" in ctl.report().reason


def test_translation_moves_the_arm_by_the_destination():
    ctl = PhaseController()
    outs = run(ctl, ToyPlant(), goal=LiftGoal(0.02, 1.0, (0.03, -0.02)))
    x = sum(o.command.arm_velocity_mps[0] for o in outs) * 0.01
    y = sum(o.command.arm_velocity_mps[1] for o in outs) * 0.01
    z = sum(o.command.arm_velocity_mps[2] for o in outs) * 0.01
    assert x == pytest.approx(0.03, abs=1e-3) and y == pytest.approx(-0.02, abs=1e-3)
    assert z <= 0.0    # came back down (to the table, or past the lift by the overtravel)
    assert ctl.report().outcome == RELEASED


def test_params_are_validated():
    from dexgrip_ros.errors import UserError

    with pytest.raises(UserError):
        PhaseParams(k_ann=1.5).validate()
    with pytest.raises(UserError):
        PhaseParams(safety_margin=float("nan")).validate()
    with pytest.raises(UserError, match="afferent_onset_spikes"):
        PhaseParams(afferent_onset_spikes=0).validate()   # a silent tick is no onset


class WedgePlant(ToyPlant):
    """An object that never reads as lifted (the measured load follows the command, as
    for a digit sliding up a tapered face) but rises off the table while the digits'
    total load exceeds its weight (up to 29 mm) and sinks back 0.4 mm a tick below it,
    the digits carrying its weight (measured) until it is back on the table."""

    def __init__(self, weight_n: float = 2.0):
        super().__init__(weight_n=weight_n, lifts=False)
        self.h = 0.0

    def observe(self, tick: int, cmd) -> Observation:
        total = cmd.load_force_thumb_n + cmd.load_force_finger_n
        self.h = min(self.h + 1e-3, 0.029) if total > self.w else max(self.h - 4e-4, 0.0)
        obs = super().observe(tick, cmd)
        if self.h > 0 and total < self.w:          # sinking: the digits carry the weight
            for d in DIGITS:
                obs.digits[d].wrench.force[2] = -self.w / 2
        return obs


def test_giving_up_lowers_the_object_before_opening():
    p = PhaseParams(loading_timeout_s=1.5)
    ctl = PhaseController(p)
    plant = WedgePlant(weight_n=1.0)
    seen = {}

    def hook(k, ctl, plant):
        if "give_up" in (ctl.events or []) and "grip" not in seen:
            seen["grip"], seen["h"] = ctl.grip, plant.h
        if "grip" in seen and plant.h > 0:
            seen.setdefault("min_grip_up", ctl.grip)
            seen["min_grip_up"] = min(seen["min_grip_up"], ctl.grip)

    outs = run(ctl, plant, hook=hook)
    rep = ctl.report()
    assert rep.outcome == NOT_LIFTED and "lift-off" in rep.reason
    assert seen["h"] > 0.02                   # off the table when it gave up
    # the grip was kept while the object was off the table, the hand opened on the table
    assert seen["min_grip_up"] >= 0.99 * seen["grip"]
    assert plant.h == 0.0
    opened = next(i for i, o in enumerate(outs) if o.phase == "release")
    assert all(o.command.grip_force_n >= 0.99 * seen["grip"] for o in outs[
        next(i for i, o in enumerate(outs) if "give_up" in o.events):opened])
    assert outs[-1].command.grip_force_n == 0.0


def test_hold_margin_decays_until_the_skin_reads_the_bands_share():
    p = PhaseParams()
    seen = {"m": []}
    band = mindlin_share(1 / (1 + p.hold_band_margin))       # 0.80 at a margin of 0.1

    def hook(k, ctl, plant):
        if ctl.phase == HOLD:
            n = seen.setdefault("n", 0)
            seen["n"] = n + 1
            seen["m"].append(ctl.margin_now)
            # the band's share, not beyond it: the margin's own annulus, no slip
            plant.share["finger"] = band + 0.03 if 150 <= n < 153 else 0.0
            if n == 149:
                seen["before"] = (ctl.margin_now, ctl.grip)

    ctl = PhaseController(p)
    run(ctl, ToyPlant(weight_n=2.0), goal=LiftGoal(0.02, 2.5), hook=hook,
        friction={"thumb": 0.5, "finger": 0.5})
    m0, grip = seen["before"]
    # 1.2 s of steady hold: the margin is well below safety_margin, the grip with it
    assert m0 < 0.5 * p.safety_margin and m0 >= p.hold_margin_min
    assert grip < (1 + p.safety_margin) * 2.0 * 1.0      # ratio 2 x 1 N per digit
    # the search ends: the margin steps up by hold_margin_step and stays there
    # (the hook's share is the next tick's observation: seen at 151-153, found at 152)
    found = seen["m"][153]
    assert found == pytest.approx(seen["m"][152] + p.hold_margin_step, abs=0.002)
    assert min(seen["m"][153:]) == pytest.approx(found, abs=1e-6)
    rep = ctl.report()
    assert rep.metrics["hold_margins_found"] == 1
    assert rep.metrics["slip_corrections"] == [0, 0]
    # no ratio step either (memory: the fused ratio)
    assert rep.memory["force_ratio"] == pytest.approx(2.0)
    assert rep.outcome == RELEASED


class SlidingPlant(ToyPlant):
    """Each digit carries at most mu x grip (it slides beyond): the measured load."""

    def __init__(self, weight_n: float = 2.0, mu: float = 0.8):
        super().__init__(weight_n=weight_n)
        self.mu = mu

    def observe(self, tick: int, cmd) -> Observation:
        total = cmd.load_force_thumb_n + cmd.load_force_finger_n
        held = min(total, 2 * self.mu * cmd.grip_force_n)
        if held > self.w:
            self.lifted = True
        obs = super().observe(tick, cmd)
        load = min(held, self.w)
        for d in DIGITS:
            obs.digits[d].wrench.force[2] = -load / 2
        return obs


def test_probe_increments_are_not_stored_to_memory():
    # the estimate says mu 1.0, the faces hold 0.7: the grip probes find the digits
    # sliding and raise the ratio until it lifts; memory gets the estimate's ratio
    ctl = PhaseController()
    run(ctl, SlidingPlant(weight_n=2.0, mu=0.7), friction={"thumb": 1.0, "finger": 1.0})
    rep = ctl.report()
    assert rep.outcome == RELEASED and rep.metrics["probe_slips"] >= 1
    assert min(1.0 / f for f in rep.friction) > 1.0            # the lift's own ratio rose
    assert rep.memory["force_ratio"] == pytest.approx(1.0)     # memory: not the probes'


def test_an_estimate_below_the_networks_training_range_is_not_extrapolated():
    # the finger's estimate 0.03 (below the network's mu 0.10-1.30 grid): taken as 0.10
    p = PhaseParams()
    ctl = PhaseController(p)
    outs = run(ctl, ToyPlant(), friction={"thumb": 0.5, "finger": 0.03})
    load = [o for o in outs if o.phase == LOADING][-1]
    assert load.force_ratio == pytest.approx(((1 + p.safety_margin) * 2.0,
                                              (1 + p.safety_margin) / p.mu_estimate_min))
    assert ctl.report().outcome == RELEASED


class UpwardWedgePlant(ToyPlant):
    """Pads on faces narrowing upward, on the table: the measured load lags the command
    by ``lag`` N, and a grip that rises while the load command is held squeezes the
    pads up the faces (the measured load falls 10 % a tick). Lifted (total > weight),
    the object is in equilibrium in the digits: the measured load is its weight."""

    def __init__(self, weight_n: float = 2.0, lag: float = 0.1):
        super().__init__(weight_n=weight_n)
        self.lag = lag
        self.prev = None
        self.squeeze = 1.0
        self.false_liftoffs = 0

    def observe(self, tick: int, cmd) -> Observation:
        total = cmd.load_force_thumb_n + cmd.load_force_finger_n
        obs = super().observe(tick, cmd)
        if not self.lifted:
            if self.prev is not None and abs(total - self.prev[0]) < 1e-9 \
                    and cmd.grip_force_n > self.prev[1] + 1e-9:
                self.squeeze *= 0.9
            elif abs(total - (self.prev or (0.0,))[0]) > 1e-9:
                self.squeeze = 1.0
            load = max(total - self.lag, 0.0) * self.squeeze if total > 0.2 else total
            for d in DIGITS:
                obs.digits[d].wrench.force[2] = -load / 2
        self.prev = (total, cmd.grip_force_n)
        return obs


def test_a_load_that_falls_during_the_grip_probe_is_not_a_liftoff():
    # the +15 deg silk taper's false lift-off: the probe's harder grip squeezed the pads
    # up the faces, the measured load fell, and "it did not follow the grip" read lifted
    plant = UpwardWedgePlant(weight_n=2.0)

    def hook(k, ctl, plant):
        if "liftoff" in (ctl.events or []) and not plant.lifted:
            plant.false_liftoffs += 1

    ctl = PhaseController()
    run(ctl, plant, friction={"thumb": 0.5, "finger": 0.5}, hook=hook)
    rep = ctl.report()
    assert plant.false_liftoffs == 0
    assert rep.metrics["probe_slips"] >= 1 and rep.outcome == RELEASED and rep.lifted


class LaggingPlant(ToyPlant):
    """On the table the pads slide along the faces: the measured load is ``f`` of the
    command (their lag), and a harder grip with the load held makes it follow (the
    sliding digits' friction grows with the grip): a probe reads slip every time."""

    def __init__(self, weight_n: float = 2.0, f: float = 0.83):
        super().__init__(weight_n=weight_n)
        self.f0 = f
        self.f = f
        self.prev = None

    def observe(self, tick: int, cmd) -> Observation:
        total = cmd.load_force_thumb_n + cmd.load_force_finger_n
        obs = super().observe(tick, cmd)
        if self.prev is not None and abs(total - self.prev[0]) < 1e-9 \
                and cmd.grip_force_n > self.prev[1]:
            self.f = min(1.0, self.f * (1 + 0.5 * (cmd.grip_force_n / self.prev[1] - 1)))
        elif self.prev is not None and abs(total - self.prev[0]) > 1e-9:
            self.f = self.f0
        if not self.lifted:
            for d in DIGITS:
                obs.digits[d].wrench.force[2] = -self.f * total / 2
        self.prev = (total, cmd.grip_force_n)
        return obs


def test_a_lag_the_probe_found_to_be_sliding_does_not_stall_the_loading():
    # a +20 deg taper under doubled noise: a steady 17 % lag of the measured load, each
    # probe found the digits sliding, the next tick's deficit started the next probe and
    # the load never rose again (62 probes, then a false lift-off)
    ctl = PhaseController(PhaseParams(loading_timeout_s=3.0))
    run(ctl, LaggingPlant(weight_n=2.0), friction={"thumb": 0.5, "finger": 0.5})
    rep = ctl.report()
    assert rep.metrics["probe_slips"] >= 1
    assert rep.outcome == RELEASED and rep.lifted


def test_the_taper_cap_allows_the_estimates_error_near_the_friction_cone():
    # mu 0.45 estimated on a face narrowing upward at 15 deg (tan 0.27): 1.5 x the
    # estimate's shaped ratio would be the ratio of mu 0.43, a 5 % error; the cap is at
    # least the shaped ratio of a face taper_cap_mu_error slipperier (mu 0.36)
    p = PhaseParams()
    a = math.radians(15)
    caps = {}
    for alpha in (a, 0.0):
        ctl = PhaseController(p)
        pc = ObjectPercept("box", "plastic", (0.05, 0.04, 0.08), alpha, (0.0, 0.0, 0.04))
        ctl.start(LiftGoal(0.02, 0.5), pc, MemoryPrior())
        ctl.mu_ann = (0.45, 0.45)
        ctl._fuse_ratio()
        caps[alpha] = ctl.dig[0].cap_shaped
    want = shape_ratio(1 / (0.45 * (1 - p.taper_cap_mu_error)), a, p.max_ratio)
    assert want > 1.2 * p.ratio_cap_factor * shape_ratio(1 / 0.45, a, p.max_ratio)
    assert caps[a] == pytest.approx(want)
    assert caps[0.0] == pytest.approx(p.ratio_cap_factor / 0.45)     # flat faces: as before


@pytest.mark.parametrize("name", ["load_time_s", "burst_rise_s", "arm_ramp_s",
                                  "translate_speed_mps", "lift_speed_mps", "tick_s"])
def test_a_zero_divisor_is_refused_at_validation_not_mid_lift(name):
    """A ramp's length or a speed of 0 passed validation and raised ZeroDivisionError in
    the loading or the arm's move; refused up front now, naming the constant."""
    from dataclasses import replace

    from dexgrip_ros.errors import UserError

    with pytest.raises(UserError, match=f"{name} must be > 0"):
        replace(PhaseParams(), **{name: 0.0}).validate()
