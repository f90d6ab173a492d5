"""Torque loads (thesis §4.3): the torsion read from a fingertip wrench and the grip it needs.

Pure functions of control/torsion.py against closed forms; the phase controller on a
toy plant whose wrenches carry a torsion once the object hangs from the digits; and the
closed loop in the simulated world with an off-centre mass (its tilt scored from the
world's truth), with the torsion rule and without it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dexgrip_ros.afferents.model import SpikeBlock
from dexgrip_ros.control.api import RELEASED, DigitSense, LiftGoal, MemoryPrior, Observation
from dexgrip_ros.control.phase import HOLD, TRANSITIONAL, PhaseController, PhaseParams
from dexgrip_ros.control.slide import PAD_RADIUS_M
from dexgrip_ros.control.torsion import (
    LUBKIN,
    PAD_ALPHA_M3_PER_N,
    PAD_E_PA,
    PAD_NU,
    combined_grip_n,
    contact_torsion_nm,
    pad_alpha_m3_per_n,
    torsion_grip_n,
)
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.sensing import ObjectPercept, TaxelBlock, UnitTable, Wrench
from dexgrip_ros.sim.skin import SkinConfig

R = PAD_RADIUS_M


def _contact(digit: str, z: float) -> np.ndarray:
    """The contact point on the digit's pad (from its centre), height z, facing the object."""
    side = 1.0 if digit == "thumb" else -1.0
    return np.array([0.0, side * math.sqrt(R * R - z * z), z])


def _wrench(digit: str, z: float, force, torsion: float) -> Wrench:
    r = _contact(digit, z)
    f = np.asarray(force, float)
    return Wrench(f, np.cross(r, f) + torsion * r / R)


# -- the torsion in a wrench -------------------------------------------------------------
@pytest.mark.parametrize("digit", DIGITS)
@pytest.mark.parametrize("z", [0.0, 4e-3, -6e-3])
@pytest.mark.parametrize("m", [0.0, 0.004, -0.03])
def test_the_torsion_is_read_whatever_the_tangential_forces_and_the_contacts_height(
        digit, z, m):
    side = 1.0 if digit == "thumb" else -1.0
    # normal force into the digit, large tangential forces along x and z: their moment
    # r x F has a y (grip-axis) component r_z F_x when the contact is off the apex
    f = [1.7, -side * 8.0, -3.0]
    assert contact_torsion_nm(f, _wrench(digit, z, f, m).torque) == pytest.approx(
        abs(m), abs=1e-12)


def test_the_grip_axis_moment_alone_is_not_the_torsion_off_the_apex():
    # the controller projects on the contact's normal: tau_y alone would read r_z F_x
    f = [2.0, -8.0, -3.0]
    w = _wrench("thumb", 6e-3, f, 0.0)
    assert abs(w.torque[1]) > 0.01                       # r_z F_x = 12 mN m
    assert contact_torsion_nm(w.force, w.torque) == pytest.approx(0.0, abs=1e-12)


def test_no_contact_no_torsion():
    assert contact_torsion_nm([0.0, -0.1, 0.0], [0.0, 0.05, 0.0]) == 0.0      # below 0.5 N
    assert contact_torsion_nm([0.0, -5.0, math.nan], [0.0, 0.05, 0.0]) == 0.0
    assert contact_torsion_nm([0.0, -5.0, 0.0], [1.0, 0.05, 0.0]) == 0.0      # off the pad
    assert contact_torsion_nm([0.0, -5.0, 0.0], [0.0, math.inf, 0.0]) == 0.0


# -- the grip a torsion needs ------------------------------------------------------------
def test_the_pad_constants_are_the_simulated_fingertips():
    cfg = SkinConfig()
    assert (PAD_E_PA, PAD_NU) == (cfg.E, cfg.nu)
    assert PhaseParams().pad_alpha_m3_per_n == PAD_ALPHA_M3_PER_N == pad_alpha_m3_per_n()
    for p in (0.5, 3.0, 12.0):
        # Hertz: a = sqrt(R delta) = (alpha P)^(1/3)
        a = math.sqrt(cfg.radius_m * cfg.indentation_for_force(p))
        assert (PAD_ALPHA_M3_PER_N * p) ** (1.0 / 3.0) == pytest.approx(a, rel=1e-12)


@pytest.mark.parametrize("m,mu", [(0.004, 0.6), (0.03, 0.35), (0.08, 1.1)])
def test_the_torsions_grip_is_lubkins_moment_inverted(m, mu):
    p = torsion_grip_n(m, mu)
    a = (PAD_ALPHA_M3_PER_N * p) ** (1.0 / 3.0)
    assert LUBKIN == pytest.approx(0.589, abs=1e-3)          # thesis eq. 4.2's 0.59
    assert LUBKIN * mu * p * a == pytest.approx(m, rel=1e-12)
    # eq. 4.2: tau_f = beta_s f_n^(4/3): twice the torque, 2^(3/4) the grip
    assert torsion_grip_n(2 * m, mu) == pytest.approx(2 ** 0.75 * p, rel=1e-12)
    assert torsion_grip_n(0.0, mu) == 0.0


@pytest.mark.parametrize("q,t", [(4.0, 1.0), (4.0, 4.0), (1.0, 9.0), (3.0, 3.5)])
def test_the_combined_grip_sits_on_the_ellipse_above_both(q, t):
    p = combined_grip_n(q, t)
    assert (q / p) ** 2 + (t / p) ** (8.0 / 3.0) == pytest.approx(1.0, abs=1e-8)
    assert max(q, t) < p <= math.sqrt(2.0) * max(q, t)
    assert combined_grip_n(q * 1.1, t) > p and combined_grip_n(q, t * 1.1) > p


def test_the_combined_grip_is_either_alone_without_the_other():
    assert combined_grip_n(3.2, 0.0) == 3.2
    assert combined_grip_n(0.0, 5.5) == 5.5
    assert combined_grip_n(0.0, 0.0) == 0.0


# -- the phase controller on a toy plant -------------------------------------------------
UNITS = UnitTable(np.array([0, 1, 2, 3], np.uint8), np.zeros(4), np.zeros(4))
NO_SPIKES = SpikeBlock(np.zeros(0, np.int64), np.zeros(0, np.int64), 10, 4, 0.0, 1e-3)
PERCEPT = ObjectPercept("box", "plastic", (0.05, 0.04, 0.08), 0.0, (0.0, 0.0, 0.04))
GOAL = LiftGoal(target_height_m=0.02, hold_duration_s=1.0)


class TorquePlant:
    """The pads touch from tick 3; lifted once the load exceeds the weight; each contact
    carries the torsion ``torsion_nm`` once the object is off its support, ramping in
    over the arm's first ``ramp_m`` of rise (the object pivoting off the table's edge);
    the table at the end."""

    def __init__(self, torsion_nm: float, weight_n: float = 2.0, ramp_m: float = 2e-3) -> None:
        self.w, self.m, self.ramp_m = weight_n, torsion_nm, ramp_m
        self.z_hand = 0.0
        self.lifted = False

    def observe(self, tick: int, cmd) -> Observation:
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
        m = self.m * min(max(self.z_hand, 0.0) / self.ramp_m, 1.0) if self.lifted else 0.0
        digits = {}
        for d in DIGITS:
            normal = np.zeros((10, 2, 2), np.float32)
            normal[:, 0, 0] = fn
            block = TaxelBlock(d, tick, tick * 0.01, 1e-3, 1e-3, normal, normal * 0, normal * 0)
            side = 1.0 if d == "thumb" else -1.0
            w = _wrench(d, 0.0, [0.0, -side * fn, -load / 2], m) if fn > 0 else \
                Wrench(np.zeros(3), np.zeros(3))
            digits[d] = DigitSense(block, UNITS, NO_SPIKES, w, 0.0, False)
        return Observation(tick, t, digits)


def run(params: PhaseParams | None = None, torsion_nm: float = 0.03):
    ctl = PhaseController(params)
    plant = TorquePlant(torsion_nm)
    cmd = ctl.start(GOAL, PERCEPT, MemoryPrior())
    ticks = []
    for k in range(3000):
        if ctl.done:
            break
        out = ctl.step(plant.observe(k, cmd))
        ticks.append((out.phase, out.command, ctl.grip))
        cmd = out.command
    return ctl, ticks


def test_the_hold_grips_for_the_torsion_and_the_rise_waits_for_the_grip():
    p = PhaseParams()
    ctl, ticks = run(p)
    rep = ctl.report()
    assert rep.outcome == RELEASED
    assert rep.metrics["peak_torsion_nm"] == pytest.approx(0.03, rel=1e-6)
    # the hold's grip: the torsion's own (at the prior's mu, with its margin) with the
    # linear load's on the ellipse, not the linear law's few newtons
    mu = 1.0 / ctl.torsion_ratio[0]
    need = torsion_grip_n((1 + p.torsion_margin) * 0.03, mu)
    hold = [g for ph, c, g in ticks if ph == HOLD]
    assert hold and min(hold) >= need
    assert need > 3 * ctl.dig[0].ratio_slip * 1.0          # the load alone needs < 1/3
    # while the grip climbed (at torsion_rate_up_nps, not grip_rate_up_nps), the arm
    # waited: ticks of the rise with the arm stopped
    rise = [(c.arm_velocity_mps[2], g) for ph, c, g in ticks if ph == TRANSITIONAL]
    assert rep.metrics["torsion_waits"] > 0
    assert sum(1 for v, _ in rise if v == 0.0) >= rep.metrics["torsion_waits"]
    # the torsion's part at its own rate on top of the linear law's (grip_rate_up_nps)
    steps = np.diff([g for _, g in rise])
    assert p.torsion_rate_up_nps * p.tick_s <= steps.max() + 1e-9
    assert steps.max() <= (p.torsion_rate_up_nps + p.grip_rate_up_nps) * p.tick_s + 1e-9


def test_without_the_torsion_rule_the_grip_ignores_the_torque():
    ctl, ticks = run(PhaseParams(torsion_rate_up_nps=0.0))
    ref, ref_ticks = run(PhaseParams(torsion_rate_up_nps=0.0), torsion_nm=0.0)
    assert ctl.report().outcome == RELEASED
    assert ctl.report().metrics["torsion_waits"] == 0
    assert [g for *_, g in ticks] == [g for *_, g in ref_ticks]


def test_a_centred_object_is_gripped_as_before():
    # no torsion: the rule never sets the grip (identical to the rule switched off)
    ctl, ticks = run(torsion_nm=0.0)
    off, off_ticks = run(PhaseParams(torsion_rate_up_nps=0.0), torsion_nm=0.0)
    assert [g for *_, g in ticks] == [g for *_, g in off_ticks]
    assert ctl.report().metrics["torsion_waits"] == 0


# -- the closed loop, an off-centre mass -------------------------------------------------
@pytest.mark.slow
def test_an_off_centre_mass_is_held_level_only_with_the_torsion_rule():
    from pathlib import Path

    from dexgrip_ros.control.closedloop import run_lift
    from dexgrip_ros.control.scoring import TILT_MAX_DEG, score
    from dexgrip_ros.control.suite import load_suite

    suite = Path(__file__).resolve().parents[3] / "config" / "suites" / "standard.yaml"
    spec = {o.name: o.spec for o in load_suite(suite)[1]}["com_x-20mm"]   # 0.4 kg plastic
    with_rule = score(run_lift(PhaseController(), spec, seed=7).trace)
    without = score(run_lift(PhaseController(PhaseParams(torsion_rate_up_nps=0.0)), spec,
                             seed=7).trace)
    assert with_rule["released"] and not with_rule["dropped"]
    assert with_rule["hold_max_tilt_deg"] < TILT_MAX_DEG and not with_rule["tilted"]
    assert without["hold_max_tilt_deg"] > 45.0 and without["tilted"]
