"""The baselines (fixed_high, fixed_low, oracle) and the suite files, without ROS.

The baselines run in the in-process loop (control/closedloop.py) on short lifts: the
fixed-high grip holds a slippery heavy box, the fixed-low one loses it, the oracle
grips with the scripted profile told the truth.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dexgrip_ros.control import scripted as sc
from dexgrip_ros.control.api import LiftGoal, MemoryPrior
from dexgrip_ros.control.baselines import (
    FIXED_HIGH_N,
    FIXED_LOW_N,
    UNKNOWN_DENSITY_KG_M3,
    FixedGrip,
    Oracle,
    Truth,
    phase_at,
    truth_of,
    weight_from_percept,
)
from dexgrip_ros.control.registry import CONTROLLERS, make_controller
from dexgrip_ros.control.suite import load_suite, object_from_dict, summarise
from dexgrip_ros.core.sensing import ObjectPercept
from dexgrip_ros.errors import UserError

ROOT = Path(__file__).resolve().parents[3]
PERCEPT = ObjectPercept("box", "unknown", (0.05, 0.04, 0.08), 0.0, (0.0, 0.0, 0.04))


def test_the_fixed_grips_are_constant_from_contact_to_release():
    ctl = FixedGrip(FIXED_HIGH_N, "fixed_high", catalogue={})
    ctl.start(LiftGoal(), PERCEPT, MemoryPrior())
    grips = [ctl._command(t).grip_force_n for t in np.arange(sc.T_LOAD, sc.T_RELEASE, 0.01)]
    assert grips == pytest.approx([FIXED_HIGH_N] * len(grips))
    assert ctl._command(0.0).grip_force_n == pytest.approx(sc.PRELOAD_N)
    assert ctl._command(sc.T_END).grip_force_n == pytest.approx(0.0)


def test_weight_guess_from_the_percept():
    w_unknown = weight_from_percept(PERCEPT, MemoryPrior(), {"wood": 600.0})
    assert w_unknown == pytest.approx(UNKNOWN_DENSITY_KG_M3 * 0.05 * 0.04 * 0.08 * 9.81)
    wood = ObjectPercept("box", "wood", (0.05, 0.04, 0.08), 0.0, (0.0, 0.0, 0.04))
    assert weight_from_percept(wood, MemoryPrior(), {"wood": 600.0}) == pytest.approx(
        600.0 * 0.05 * 0.04 * 0.08 * 9.81)
    assert weight_from_percept(wood, MemoryPrior(density_kg_m3=1000.0), {"wood": 600.0}) == \
        pytest.approx(1000.0 * 0.05 * 0.04 * 0.08 * 9.81)


def test_the_oracle_uses_the_truth_and_needs_it():
    ctl = Oracle(Truth(0.5, 0.35, 0.3))
    ctl.start(LiftGoal(), PERCEPT, MemoryPrior())
    ref = sc.lift_command(0.5, None, params=(0.5 * 9.81, 0.35, 0.3))
    assert ctl._command(0.5).grip_force_n == pytest.approx(ref.grip_force_n)
    with pytest.raises(UserError, match="true mass and mu"):
        make_controller("oracle")
    with pytest.raises(UserError, match="mu_static must be"):
        Truth(0.5, math.nan, 0.3).validate()
    with pytest.raises(UserError, match="unknown controller"):
        make_controller("magic")
    assert CONTROLLERS[0] == "phase"


def test_schedule_phases_are_the_scored_names():
    assert [phase_at(t) for t in (0.1, 0.3, 0.7, 1.0, 1.6, 2.15, 2.3, 2.6)] == [
        "preload", "load", "transitional", "hold", "replace", "unloading", "release", "release"]


@pytest.mark.parametrize("name,grip,holds", [("fixed_high", FIXED_HIGH_N, True),
                                            ("fixed_low", FIXED_LOW_N, False)])
def test_fixed_grips_in_the_loop(name, grip, holds):
    """0.5 kg of silk (mu 0.35): GF_min = 4.9 N / 0.7 = 7 N; 30 N holds it, 3 N does not."""
    from dexgrip_ros.control.closedloop import run_lift
    from dexgrip_ros.control.scoring import score

    spec = object_from_dict({"name": "silk", "material": "silk", "mass_kg": 0.5}).spec
    res = run_lift(make_controller(name, truth_of(spec)), spec, LiftGoal(0.02, 0.3), seed=1)
    s = score(res.trace)
    assert res.report.peak_grip_force_n == pytest.approx(grip)
    if holds:
        assert s["lifted"] and s["released"] and not s["dropped"], s
        assert res.report.outcome == "released"
    else:
        assert s["dropped"] or not s["lifted"], s


def test_suite_files_load():
    name, objs = load_suite(ROOT / "config" / "suites" / "standard.yaml")
    assert name == "standard" and len(objs) >= 40
    mus = [m.mu_static for o in objs for m in o.spec.face_materials.values()]
    masses = [o.spec.mass for o in objs]
    tapers = [o.spec.surface_angle_deg for o in objs]
    assert min(mus) <= 0.2 and max(mus) >= 1.2
    assert min(masses) <= 0.05 and max(masses) >= 1.0
    assert min(tapers) <= -20 and max(tapers) >= 20
    assert any(any(c != 0 for c in o.spec.com_offset_m) for o in objs)
    assert any(o.unknown for o in objs) and any(not o.unknown for o in objs)
    assert any(o.spec.material_finger is not None for o in objs)
    by_look: dict[str, set] = {}
    for o in objs:
        by_look.setdefault(o.spec.visual_id, set()).add(o.spec.material.mu_static)
    assert any(len(v) >= 3 for v in by_look.values())   # look-alikes of different mu
    _, tiny = load_suite(ROOT / "config" / "suites" / "tiny.yaml")
    assert 2 <= len(tiny) <= 3 and any(o.spec.material_finger for o in tiny)


@pytest.mark.parametrize("text,match", [
    ("objects: []", "non-empty 'objects'"),
    ("objects: [{material: cheese}]", "unknown material 'cheese'"),
    ("objects: [{material: wood, colour: red}]", "unknown key"),
    ("objects: [{name: a, material: wood}, {name: a, material: silk}]", "repeated: a"),
    ("objects: [{material: wood, mu: -1}]", "mu must be in"),
    ("objects: [{material: [wood]}]", "unknown material"),
    ("objects: [{material: {x: 1}}]", "unknown material"),
    ("objects: [{material: wood, material_finger: [x]}]", "unknown material_finger"),
    ("objects: [{material: wood, mu: [1]}]", "mu"),
    ("objects: [{material: wood, mass_kg: [1]}]", "mass_kg"),
    ("objects: [{material: wood, size_m: {a: 1}}]", "size_m"),
    ("[1", "not YAML"),
])
def test_bad_suite_files(tmp_path, text, match):
    p = tmp_path / "s.yaml"
    p.write_text(text)
    with pytest.raises(UserError, match=match):
        load_suite(p)


def test_summary_per_controller():
    rows = [{"controller": "a", "released": True, "dropped": False, "lifted": True,
             "hold_safety_margin": 0.2, "peak_grip_force_n": 5.0, "slip_events": 1,
             "time_to_liftoff_s": 0.5},
            {"controller": "a", "released": False, "dropped": True, "lifted": True,
             "hold_safety_margin": None, "peak_grip_force_n": 3.0, "slip_events": 2,
             "time_to_liftoff_s": 0.7},
            {"controller": "b", "released": True, "dropped": False, "lifted": True,
             "hold_safety_margin": 3.0, "peak_grip_force_n": 30.0, "slip_events": 0,
             "time_to_liftoff_s": 0.6, "tilted": True}]
    s = summarise(rows)
    assert s["a"] == {"lifts": 2, "success": 1, "drops": 1, "not_lifted": 0, "tilted": 0,
                      "median_hold_safety_margin": 0.2, "median_peak_grip_force_n": 4.0,
                      "slip_events": 3, "median_time_to_liftoff_s": 0.6}
    assert s["b"]["success"] == 1 and s["b"]["median_hold_safety_margin"] == 3.0
    assert s["b"]["tilted"] == 1       # counted apart, still a success


def test_mu_is_the_materials_on_every_face_of_it():
    """``mu`` overrides the material's friction: a finger face named the same material has
    it too (it fell back to the catalogue's); another material keeps its own unless
    ``mu_finger``."""
    def faces(**d):
        spec = object_from_dict({"name": "o", "mass_kg": 0.2, **d}).spec
        return tuple(spec.face_materials[f].mu_static for f in ("thumb", "finger"))

    assert faces(material="glass", mu=0.3) == (0.3, 0.3)
    assert faces(material="glass", mu=0.3, material_finger="glass") == (0.3, 0.3)
    assert faces(material="glass", mu=0.3, material_finger="wood") == (0.3, 0.5)
    assert faces(material="glass", mu=0.3, mu_finger=0.9) == (0.3, 0.9)
    assert faces(material="glass", material_finger="glass", mu_finger=0.4) == (0.7, 0.4)
