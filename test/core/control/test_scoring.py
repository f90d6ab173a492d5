"""score() on hand-made traces: lift-off, drop, release, slips, the hold margin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dexgrip_ros.control.scoring import (
    SCORE_KEYS,
    LiftTrace,
    TraceBuilder,
    load_per_grip,
    min_grip_force,
    score,
)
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
