"""The phase controller's rise and hold as read from the fingertip wrenches, on synthetic
observations: the in-grasp slide (control/slide.py) and the torque load (control/torsion.py).

A toy plant as in test_phase.py (the pads touch, the object rides with the digits above
its weight), whose fingertip wrenches carry the moment of each contact's position on
its pad (torque = r x F about the pad's centre) and a torsion about its normal.
``roll_mm(t_hold)`` sets how far the thumb's contact has run down its pad and the
finger's up (the object rolling) at a time into the hold; ``torsion_nm`` the torsion
each contact carries once the object is off its support.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dexgrip_ros.control.api import RELEASED, DigitSense, LiftGoal, MemoryPrior, Observation
from dexgrip_ros.control.phase import HOLD, TRANSITIONAL, PhaseController, PhaseParams
from dexgrip_ros.control.slide import PAD_RADIUS_M
from dexgrip_ros.control.torsion import torsion_grip_n
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.sensing import TaxelBlock, Wrench

from .toyplant import NO_SPIKES, PERCEPT, TOUCH_SPIKES, UNITS, pad_wrench

GOAL = LiftGoal(target_height_m=0.02, hold_duration_s=1.0)


class RollingPlant:
    """Contact from tick 3; lifted once the load exceeds the weight; table at the end.

    Once lifted each contact carries ``torsion_nm``, ramping in over the arm's first
    ``torsion_ramp_m`` of rise (the object pivoting off the table's edge).
    """

    def __init__(self, roll_mm=lambda t: 0.0, weight_n: float = 2.0,
                 start_phase: str = HOLD, torsion_nm: float = 0.0,
                 torsion_ramp_m: float = 2e-3) -> None:
        self.w = weight_n
        self.start_phase = start_phase
        self.roll_mm = roll_mm
        self.m, self.ramp_m = torsion_nm, torsion_ramp_m
        self.z_hand = 0.0
        self.lifted = False
        self.t_hold0: float | None = None

    def observe(self, tick: int, cmd, phase: str) -> Observation:
        t = (tick + 1) * 0.01
        self.z_hand += cmd.arm_velocity_mps[2] * 0.01
        total = cmd.load_force_thumb_n + cmd.load_force_finger_n
        if total > self.w:
            self.lifted = True
        if self.lifted and self.z_hand <= 1e-4 and cmd.arm_velocity_mps[2] < 0:
            self.lifted = False
            self.w = 0.3 * self.w
        load = min(total, self.w)
        fn = cmd.grip_force_n if tick >= 3 and cmd.grip_force_n > 0.01 else 0.0
        if phase == self.start_phase and self.t_hold0 is None:
            self.t_hold0 = t
        dz = 1e-3 * self.roll_mm(t - self.t_hold0) if self.t_hold0 is not None else 0.0
        m = self.m * min(max(self.z_hand, 0.0) / self.ramp_m, 1.0) if self.lifted else 0.0
        digits = {}
        for d, z in zip(DIGITS, (-dz, dz), strict=True):
            normal = np.zeros((10, 2, 2), np.float32)
            normal[:, 0, 0] = fn
            block = TaxelBlock(d, tick, tick * 0.01, 1e-3, 1e-3, normal, normal * 0, normal * 0)
            w = pad_wrench(d, fn, load / 2, z, m) if fn > 0 else Wrench(np.zeros(3), np.zeros(3))
            digits[d] = DigitSense(block, UNITS, TOUCH_SPIKES if fn > 0 else NO_SPIKES, w,
                                   0.0, False)
        return Observation(tick, t, digits)


def run(params: PhaseParams | None = None, roll_mm=lambda t: 0.0, start_phase: str = HOLD,
        torsion_nm: float = 0.0):
    """Ticks of (phase before the step, its output, margin after, grip before)."""
    ctl = PhaseController(params)
    plant = RollingPlant(roll_mm, start_phase=start_phase, torsion_nm=torsion_nm)
    cmd = ctl.start(GOAL, PERCEPT, MemoryPrior())
    ticks = []
    for k in range(3000):
        if ctl.done:
            break
        phase, grip = ctl.phase, ctl.grip
        out = ctl.step(plant.observe(k, cmd, phase))
        ticks.append((phase, out, ctl.margin_now, grip))
        cmd = out.command
    return ctl, ticks


def ramp(to_mm: float, t0: float = 0.4, rate_mm_s: float = 5.0):
    return lambda t: min(max(t - t0, 0.0) * rate_mm_s, to_mm)


def test_an_upright_hold_senses_no_slide():
    ctl, ticks = run()
    rep = ctl.report()
    assert rep.outcome == RELEASED and rep.reason == "" and rep.memory is not None
    assert rep.metrics["slide_events"] == 0 and rep.metrics["slide_shift_mm"] < 1e-3
    hold = [o for ph, o, *_ in ticks if ph == HOLD]
    assert hold and all(o.command.load_force_thumb_n == pytest.approx(
        o.command.load_force_finger_n) for o in hold)


def test_a_roll_in_the_hold_restores_the_margin_and_parts_the_loads_against_it():
    p = PhaseParams()
    ctl, ticks = run(p, ramp(0.6))
    events = [k for k, (ph, o, *_) in enumerate(ticks) if "slide" in o.events]
    assert events and all(ticks[k][0] == HOLD for k in events)
    assert ticks[events[0]][2] == pytest.approx(p.safety_margin)        # margin restored
    # after the roll: the thumb's contact sits 0.6 mm lower on its pad, the finger's
    # higher (roll -0.6/25 rad): the thumb's load is lowered, the finger's raised by
    # slide_gain x grip x roll, a couple that turns the object back
    ph, last, _, grip = [t for t in ticks if t[0] == HOLD][-1]
    c = last.command
    roll = -0.6e-3 / PAD_RADIUS_M
    assert c.load_force_thumb_n < c.load_force_finger_n
    assert c.load_force_thumb_n - c.load_force_finger_n == pytest.approx(
        p.slide_gain * grip * roll, rel=0.05)
    rep = ctl.report()
    # below the report bound (1 mm): a corrected slide, a clean release, remembered
    assert rep.outcome == RELEASED and rep.reason == "" and rep.memory is not None
    assert rep.metrics["slide_events"] == len(events) >= 1
    assert rep.metrics["slide_shift_mm"] == pytest.approx(0.6, abs=0.02)
    assert rep.metrics["slide_roll_deg"] == pytest.approx(math.degrees(-roll), rel=0.02)


def test_a_slide_past_the_bound_is_reported_and_not_remembered():
    ctl, ticks = run(PhaseParams(), ramp(1.5))
    rep = ctl.report()
    assert rep.outcome == RELEASED
    assert rep.reason.startswith("slid in the grasp") and "1.5 mm" in rep.reason
    assert rep.memory is None and rep.last_object is None
    assert rep.metrics["slide_events"] >= 3


def test_without_the_servo_the_slide_is_sensed_but_the_loads_stay_equal():
    ctl, ticks = run(PhaseParams(slide_gain=0.0), ramp(0.6))
    assert ctl.report().metrics["slide_events"] >= 1
    assert all(o.command.load_force_thumb_n == pytest.approx(o.command.load_force_finger_n)
               for ph, o, *_ in ticks if ph == HOLD)


def test_a_roll_during_the_rise_is_sensed_and_corrected_from_lift_off():
    """The reference is the rise's first tick: a roll as the arm lifts is a slide too."""
    ctl, ticks = run(PhaseParams(), ramp(0.6, t0=0.05, rate_mm_s=10.0), TRANSITIONAL)
    first = next(k for k, (ph, o, *_) in enumerate(ticks) if "slide" in o.events)
    assert ticks[first][0] == TRANSITIONAL
    c = [o for ph, o, *_ in ticks if ph == HOLD][-1].command
    assert c.load_force_thumb_n < c.load_force_finger_n


# -- the torque load (control/torsion.py): each tick's grip is its command's, its phase the
# -- output's (the state after the step)
def test_the_hold_grips_for_the_torsion_and_the_rise_waits_for_the_grip():
    p = PhaseParams()
    ctl, ticks = run(p, torsion_nm=0.03)
    rep = ctl.report()
    assert rep.outcome == RELEASED
    assert rep.metrics["peak_torsion_nm"] == pytest.approx(0.03, rel=1e-6)
    # the hold's grip: the torsion's own (at the prior's mu, with its margin) with the
    # linear load's on the ellipse, not the linear law's few newtons
    mu = 1.0 / ctl.torsion_ratio[0]
    need = torsion_grip_n((1 + p.torsion_margin) * 0.03, mu)
    hold = [o.command.grip_force_n for _, o, *_ in ticks if o.phase == HOLD]
    assert hold and min(hold) >= need
    assert need > 3 * ctl.dig[0].ratio_slip * 1.0          # the load alone needs < 1/3
    # while the grip climbed (at torsion_rate_up_nps, not grip_rate_up_nps), the arm
    # waited: ticks of the rise with the arm stopped
    rise = [(o.command.arm_velocity_mps[2], o.command.grip_force_n) for _, o, *_ in ticks
            if o.phase == TRANSITIONAL]
    assert rep.metrics["torsion_waits"] > 0
    assert sum(1 for v, _ in rise if v == 0.0) >= rep.metrics["torsion_waits"]
    # the torsion's part at its own rate on top of the linear law's (grip_rate_up_nps)
    steps = np.diff([g for _, g in rise])
    assert p.torsion_rate_up_nps * p.tick_s <= steps.max() + 1e-9
    assert steps.max() <= (p.torsion_rate_up_nps + p.grip_rate_up_nps) * p.tick_s + 1e-9


def _grips(ticks) -> list[float]:
    return [o.command.grip_force_n for _, o, *_ in ticks]


def test_without_the_torsion_rule_the_grip_ignores_the_torque():
    ctl, ticks = run(PhaseParams(torsion_rate_up_nps=0.0), torsion_nm=0.03)
    ref, ref_ticks = run(PhaseParams(torsion_rate_up_nps=0.0))
    assert ctl.report().outcome == RELEASED
    assert ctl.report().metrics["torsion_waits"] == 0
    assert _grips(ticks) == _grips(ref_ticks)


def test_a_centred_object_is_gripped_as_before():
    # no torsion: the rule never sets the grip (identical to the rule switched off)
    ctl, ticks = run()
    off, off_ticks = run(PhaseParams(torsion_rate_up_nps=0.0))
    assert _grips(ticks) == _grips(off_ticks)
    assert ctl.report().metrics["torsion_waits"] == 0
