"""Closed-loop lifts in the simulated world (no ROS): the phase controller end to end.

Each lift costs a few seconds of CPU; the module keeps to a handful of them. The
friction estimate is the in-grasp network (as estimator_node makes it) where the
estimate matters, or absent (``friction=False``: memory or the controller's prior)
where the slip loop or memory is under test; slip, lift-off and table contact come from
the sensing only.
"""

from __future__ import annotations

import numpy as np
import pytest

from dexgrip_ros.control.api import RELEASED, LiftGoal, MemoryPrior
from dexgrip_ros.control.closedloop import run_lift, trace_commands
from dexgrip_ros.control.phase import PhaseController
from dexgrip_ros.control.scoring import score
from dexgrip_ros.core.materials import Material
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.sim import world as world_mod

GOAL = LiftGoal(target_height_m=0.02, hold_duration_s=0.5)


def box(mu: float, mass: float, taper: float = 0.0, name: str = "plastic") -> ObjectSpec:
    return ObjectSpec(material=Material.uniform(mu, name, 1050.0), mass_kg=mass,
                      surface_angle_deg=taper, visual_id=f"{name}-box")


@pytest.fixture(scope="module")
def light_grippy():
    spec = box(1.0, 0.1)
    return spec, run_lift(PhaseController(), spec, GOAL)       # the in-grasp estimator


@pytest.fixture(scope="module")
def reference():
    """A lift that needs its slip loop: no estimate, and mu 0.2 below the conservative
    prior's 0.4, so slips are corrected in loading and after lift-off."""
    spec = box(0.2, 0.1)
    return spec, run_lift(PhaseController(), spec, LiftGoal(0.02, 1.0), friction=False)


@pytest.mark.parametrize("mu,mass,taper", [(0.3, 0.5, 0.0), (0.8, 0.2, 10.0)])
def test_lifts_holds_replaces_releases(mu, mass, taper):
    spec = box(mu, mass, taper)
    res = run_lift(PhaseController(), spec, GOAL)               # the in-grasp estimator
    s = score(res.trace)
    assert res.report.outcome == RELEASED, res.report.reason
    assert s["lifted"] and s["released"] and not s["dropped"]
    assert s["max_lift_m"] > 0.015
    assert 0.1 <= s["hold_safety_margin"] <= 0.4, s["hold_safety_margin"]
    # the world's orientation reaches the scorer: held upright, not carried turned
    assert s["hold_max_tilt_deg"] is not None and s["hold_max_tilt_deg"] < 5.0
    assert not s["tilted"]


def test_light_grippy_object(light_grippy):
    spec, res = light_grippy
    s = score(res.trace)
    assert res.report.outcome == RELEASED and s["released"] and not s["dropped"]
    assert 0.1 <= s["hold_safety_margin"] <= 0.6, s["hold_safety_margin"]
    # the controller's own lift-off time is close to the truth's
    assert abs(res.report.time_to_liftoff_s - s["time_to_liftoff_s"]) < 0.1


def test_controller_never_reads_truth(reference, monkeypatch):
    """Zero the world's truth (slipping/contact flags, slip shares, table contact): the
    commands are the same, tick for tick."""
    spec, ref = reference
    assert ref.report.outcome == RELEASED
    assert sum(ref.report.metrics["slip_corrections"]) >= 2      # the slip loop acted
    real = world_mod.GripperWorld._result

    def blind(self, table):
        r = real(self, (False, 0.0))
        r.taxel_flags[...] = False
        r.values[world_mod.V_SKIN:] = np.where(
            (np.arange(r.values.size - world_mod.V_SKIN) % world_mod.N_SKIN_SUMS)
            == world_mod.N_SKIN_SUMS - 1, 0.0, r.values[world_mod.V_SKIN:])
        return r

    monkeypatch.setattr(world_mod.GripperWorld, "_result", blind)
    res = run_lift(PhaseController(), spec, LiftGoal(0.02, 1.0), friction=False)
    assert not res.trace.table_contact.any() and not res.trace.true_slip_share.any()
    np.testing.assert_array_equal(trace_commands(res.trace), trace_commands(ref.trace))
    assert list(res.trace.phase) == list(ref.trace.phase)


def test_second_lift_learns_from_memory():
    """No estimator, no memory: the first lift starts from the prior mu and a low
    density; the second starts from what the first stored."""
    spec = box(0.35, 0.3, name="silk")
    first = run_lift(PhaseController(), spec, GOAL, friction=False)
    s1 = score(first.trace)
    mem = first.report.memory
    assert first.report.outcome == RELEASED and mem is not None
    prior = MemoryPrior(density_kg_m3=mem["density_kg_m3"], force_ratio=mem["force_ratio"],
                        friction=mem["friction"], lift_count=1)
    second = run_lift(PhaseController(), spec, GOAL, prior, seed=1, friction=False)
    s2 = score(second.trace)
    assert second.report.outcome == RELEASED
    assert second.report.metrics["friction_source"] == "memory"
    assert s2["slip_events"] <= s1["slip_events"]
    assert s2["time_to_liftoff_s"] < s1["time_to_liftoff_s"] - 0.2
