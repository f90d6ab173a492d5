"""The phase controller's hold with an in-grasp slide, on synthetic observations.

A toy plant as in test_phase.py (the pads touch, the object rides with the digits above
its weight), whose fingertip wrenches carry the moment of each contact's position on
its pad (torque = r x F about the pad's centre). ``roll_mm(t_hold)`` sets how far the
thumb's contact has run down its pad and the finger's up (the object rolling) at a time
into the hold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dexgrip_ros.afferents.model import SpikeBlock
from dexgrip_ros.control.api import RELEASED, DigitSense, LiftGoal, MemoryPrior, Observation
from dexgrip_ros.control.phase import HOLD, TRANSITIONAL, PhaseController, PhaseParams
from dexgrip_ros.control.slide import PAD_RADIUS_M
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.sensing import ObjectPercept, TaxelBlock, UnitTable, Wrench

UNITS = UnitTable(np.array([0, 1, 2, 3], np.uint8), np.zeros(4), np.zeros(4))
NO_SPIKES = SpikeBlock(np.zeros(0, np.int64), np.zeros(0, np.int64), 10, 4, 0.0, 1e-3)
PERCEPT = ObjectPercept("box", "plastic", (0.05, 0.04, 0.08), 0.0, (0.0, 0.0, 0.04))
GOAL = LiftGoal(target_height_m=0.02, hold_duration_s=1.0)


def _wrench(digit: str, z: float, grip: float, load: float) -> Wrench:
    side = 1.0 if digit == "thumb" else -1.0
    r = np.array([0.0, side * math.sqrt(PAD_RADIUS_M ** 2 - z * z), z])
    f = np.array([0.0, -side * grip, -load])
    return Wrench(f, np.cross(r, f))


class RollingPlant:
    """Contact from tick 3; lifted once the load exceeds the weight; table at the end."""

    def __init__(self, roll_mm=lambda t: 0.0, weight_n: float = 2.0,
                 start_phase: str = HOLD) -> None:
        self.w = weight_n
        self.start_phase = start_phase
        self.roll_mm = roll_mm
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
        digits = {}
        for d, z in zip(DIGITS, (-dz, dz), strict=True):
            normal = np.zeros((10, 2, 2), np.float32)
            normal[:, 0, 0] = fn
            block = TaxelBlock(d, tick, tick * 0.01, 1e-3, 1e-3, normal, normal * 0, normal * 0)
            w = _wrench(d, z, fn, load / 2) if fn > 0 else Wrench(np.zeros(3), np.zeros(3))
            digits[d] = DigitSense(block, UNITS, NO_SPIKES, w, 0.0, False)
        return Observation(tick, t, digits)


def run(params: PhaseParams | None = None, roll_mm=lambda t: 0.0, start_phase: str = HOLD):
    ctl = PhaseController(params)
    plant = RollingPlant(roll_mm, start_phase=start_phase)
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
