"""score() on hand-made traces: lift-off, drop, release, slips, the hold margin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dexgrip_ros.control.scoring import (
    SCORE_KEYS,
    TILT_MAX_DEG,
    LiftTrace,
    TraceBuilder,
    load_per_grip,
    min_grip_force,
    rotation_angle_rad,
    score,
)
from dexgrip_ros.control.suite import lift_summary, succeeded
from dexgrip_ros.core.constants import GRAVITY_MPS2
from dexgrip_ros.errors import UserError


def build(phases, z, table, normal, grip=2.0, slip=None, mass=0.2, mu=(0.5, 0.5)):
    tb = TraceBuilder(mu_true=mu, mass_kg=mass)
    for i, ph in enumerate(phases):
        s = slip[i] if slip is not None else (0.0, 0.0)
        tb.add(t=0.01 * (i + 1), phase=ph, grip_force_n=grip, load_force_n=(1.0, 1.0),
               arm_velocity_mps=(0, 0, 0), slip_share=s, slip_onset=(False, False),
               object_z_m=z[i], table_contact=table[i], true_slip_share=s,
               contact_normal_n=(normal[i], normal[i]),
               contact_tangential_n=((0.0, 0.0), (0.0, 0.0)))
    return tb.build()


def lift(n_hold=50, drop_at=None, grip=2.0, slip=None):
    phases = ["approach"] * 5 + ["loading"] * 10 + ["transitional"] * 10 + \
        ["hold"] * n_hold + ["replace"] * 10 + ["unloading"] * 5 + ["release"] * 5
    n = len(phases)
    z = np.full(n, 0.04)
    z[15:75] = 0.06
    table = np.ones(n, bool)
    table[15:75] = False
    normal = np.full(n, 2.0)
    normal[:3] = 0.0
    normal[-2:] = 0.0
    if drop_at is not None:
        normal[drop_at:] = 0.0
        z[drop_at:drop_at + 5] = 0.055
    return build(phases, z, table, normal, grip, slip)


def test_a_clean_lift():
    s = score(lift())
    assert set(SCORE_KEYS) <= set(s)
    assert s["lifted"] and s["released"] and not s["dropped"]
    gf_min = 0.2 * GRAVITY_MPS2 / 1.0
    assert s["hold_safety_margin"] == pytest.approx(2.0 / gf_min - 1.0)
    assert s["time_to_liftoff_s"] == pytest.approx(0.16)   # end of the first tick off
    assert [p["name"] for p in s["phases"]] == ["approach", "loading", "transitional", "hold",
                                                "replace", "unloading", "release"]
    assert s["mu_estimate"] == {"thumb": None, "finger": None}


def test_a_drop_is_a_drop_not_a_release():
    s = score(lift(drop_at=40))
    assert s["lifted"] and s["dropped"] and not s["released"]


def test_slip_events_count_onsets_after_quiet():
    n = 100
    slip = [(0.0, 0.0)] * n
    for i in (30, 31, 32, 50, 51):   # one onset at 30; 50 follows < 10 quiet ticks -> 2nd?
        slip[i] = (0.5, 0.0)
    s = score(lift(slip=slip))
    assert s["slip_events"] == 2   # 30 and 50 (17 quiet ticks between)
    assert s["max_slip_fraction"] == pytest.approx(0.5)


def test_min_grip_force_parallel_and_tapered():
    assert min_grip_force(2.0, (0.5, 1.5)) == pytest.approx(1.0)   # L / (mu1 + mu2)
    a = math.radians(10)
    assert load_per_grip(0.8, a) < 0.8 < load_per_grip(0.8, -a)
    assert min_grip_force(1.0, (0.1, 0.1), math.radians(20)) == math.inf


def test_a_malformed_trace_is_refused():
    tr = lift()
    with pytest.raises(UserError):
        LiftTrace(**{**tr.__dict__, "grip_force_n": tr.grip_force_n[:-1]})


def quat_about_x(deg):
    h = math.radians(deg) / 2.0
    return (math.sin(h), 0.0, 0.0, math.cos(h))


def tilted_lift(roll_deg_in_hold):
    """lift() with the object's orientation: upright, rolled ``roll_deg_in_hold`` in the hold."""
    tr = lift()
    tb = TraceBuilder(mu_true=tr.mu_true, mass_kg=tr.mass_kg)
    for i in range(len(tr)):
        roll = roll_deg_in_hold if tr.phase[i] == "hold" and i > 40 else 0.0
        tb.add(t=float(tr.t[i]), phase=str(tr.phase[i]), grip_force_n=2.0,
               load_force_n=(1.0, 1.0), arm_velocity_mps=(0, 0, 0), slip_share=(0.0, 0.0),
               slip_onset=(False, False), object_z_m=float(tr.object_z_m[i]),
               table_contact=bool(tr.table_contact[i]), true_slip_share=(0.0, 0.0),
               contact_normal_n=tuple(tr.contact_normal_n[i]),
               contact_tangential_n=((0.0, 0.0), (0.0, 0.0)),
               # a resting orientation that is not the identity: the tilt is relative
               object_orientation=_compose(quat_about_x(roll), (0.0, 0.0, 0.3826834, 0.9238795)))
    return tb.build()


def _compose(a, b):
    """Quaternion product a * b (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def test_rotation_angle():
    assert rotation_angle_rad(quat_about_x(0), quat_about_x(30)) == pytest.approx(math.radians(30))
    # q and -q are one orientation
    q = quat_about_x(20)
    assert rotation_angle_rad(q, tuple(-c for c in q)) == pytest.approx(0.0, abs=1e-7)
    assert math.isnan(rotation_angle_rad((0, 0, 0, 0), q))


def test_a_block_carried_turned_in_the_hold_is_tilted():
    upright, rolled = score(tilted_lift(3.0)), score(tilted_lift(40.0))
    assert upright["hold_max_tilt_deg"] == pytest.approx(3.0, abs=1e-6)
    assert not upright["tilted"] and succeeded(upright)
    # released on the table and not dropped, but carried wedged: counted apart
    assert rolled["released"] and not rolled["dropped"]
    assert rolled["hold_max_tilt_deg"] == pytest.approx(40.0, abs=1e-6)
    assert rolled["hold_max_tilt_deg"] > TILT_MAX_DEG
    assert rolled["tilted"]
    summary = lift_summary([upright, rolled])
    assert summary["tilted"] == 1 and summary["success"] == 2


def test_no_orientation_no_tilt_claimed():
    s = score(lift())
    assert s["hold_max_tilt_deg"] is None and not s["tilted"]


def test_an_off_centre_mass_needs_the_grip_its_torque_needs():
    from dexgrip_ros.control.torsion import LUBKIN, PAD_ALPHA_M3_PER_N

    tr = lift(grip=20.0)
    # 0.4 kg, 20 mm off the grip axis, mu 0.5 per face: the torque 78 mN m needs more
    # grip than the weight (3.9 N): both contacts' full-slip moments hold it
    tr = LiftTrace(**{**tr.__dict__, "mass_kg": 0.4, "com_lever_m": 0.02})
    s = score(tr)
    m = 0.4 * GRAVITY_MPS2 * 0.02
    p = s["gf_min_n"]
    a = (PAD_ALPHA_M3_PER_N * p) ** (1.0 / 3.0)
    assert 2 * LUBKIN * 0.5 * p * a == pytest.approx(m, rel=1e-9)
    assert p > 2 * 0.4 * GRAVITY_MPS2 / 1.0
    assert s["hold_safety_margin"] == pytest.approx(20.0 / p - 1.0)
    # no lever, the linear GF_min as before; a lever too small to matter changes nothing
    assert min_grip_force(3.9, (0.5, 0.5)) == min_grip_force(3.9, (0.5, 0.5), 0.0, 1e-6)
