"""Torque loads (thesis §4.3): the torsion read from a fingertip wrench and the grip it needs.

Pure functions of control/torsion.py against closed forms, and the closed loop in the
simulated world with an off-centre mass (its tilt scored from the world's truth), with
the torsion rule and without it. The phase controller on a toy plant whose wrenches
carry a torsion: test_slide_hold.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dexgrip_ros.control.phase import PhaseController, PhaseParams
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
from dexgrip_ros.core.sensing import Wrench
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


# (the phase controller on a toy plant: test_slide_hold.py)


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
