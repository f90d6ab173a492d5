"""Shape adaptation near the friction cone (thesis §4.4, §2.12.1): the friction margin.

On a face narrowing upward the grip law's ratio is at least the shaped ratio of a face
``taper_friction_margin`` slipperier than the slip ratio in use (a margin on the normal
force, as people keep it across surface angles), also once the hold's margin search has
brought the grip margin below it. Flat and widening faces keep (1 + margin) x the
shaped ratio. Pads a grip probe found sliding whole on such a face keep at least the
ratio of the sliding friction their wrenches read. The closed-loop lift of the standard
suite's +15 deg silk taper is the slow test at the end.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dexgrip_ros.control.api import (
    RELEASED,
    DigitSense,
    LiftGoal,
    MemoryPrior,
    Observation,
)
from dexgrip_ros.control.phase import (
    HOLD,
    LOADING,
    PhaseController,
    PhaseParams,
    face_friction,
    law_flat_ratio,
    law_ratio,
    shape_ratio,
)
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.sensing import ObjectPercept, TaxelBlock

from .toyplant import NO_SPIKES, TOUCH_SPIKES, UNITS, pad_wrench

SILK_MU = 0.35


def _observe(tick: int, cmd, state: dict, weight_n: float = 2.0) -> Observation:
    """test_phase's toy plant: the object rides with the digits above its weight."""
    state["z"] += cmd.arm_velocity_mps[2] * 0.01
    total = cmd.load_force_thumb_n + cmd.load_force_finger_n
    if total > weight_n:
        state["lifted"] = True
    if state["lifted"] and state["z"] <= 1e-4 and cmd.arm_velocity_mps[2] < 0:
        state["lifted"], state["w"] = False, 0.3 * state["w"]    # the table takes it
    load = min(total, state["w"])
    fn = cmd.grip_force_n if tick >= 3 and cmd.grip_force_n > 0.01 else 0.0
    digits = {}
    for d in DIGITS:
        normal = np.zeros((10, 2, 2), np.float32)
        normal[:, 0, 0] = fn
        block = TaxelBlock(d, tick, tick * 0.01, 1e-3, 1e-3, normal, normal * 0, normal * 0)
        wrench = pad_wrench(d, fn, load / 2)
        digits[d] = DigitSense(block, UNITS, TOUCH_SPIKES if fn > 0 else NO_SPIKES, wrench,
                               0.0, False)
    return Observation(tick, (tick + 1) * 0.01, digits)


def _lift(alpha_rad: float, params: PhaseParams | None = None, hold_s: float = 0.5):
    """A 2 N silk box whose faces taper by ``alpha_rad``, the estimate mu 0.35 on both."""
    ctl = PhaseController(params or PhaseParams())
    pc = ObjectPercept("box", "silk", (0.05, 0.04, 0.08), alpha_rad, (0.0, 0.0, 0.04))
    cmd = ctl.start(LiftGoal(target_height_m=0.02, hold_duration_s=hold_s), pc,
                    MemoryPrior())
    state = {"z": 0.0, "lifted": False, "w": 2.0}
    outs = []
    ctl.margins = []                          # the grip margin after each tick
    for k in range(4000):
        if ctl.done:
            break
        obs = _observe(k, cmd, state)
        if ctl.preload.window is not None and k == ctl.preload.window[1]:
            obs = Observation(obs.tick, obs.t, obs.digits,
                              {"thumb": SILK_MU, "finger": SILK_MU})
        out = ctl.step(obs)
        outs.append(out)
        ctl.margins.append((out.phase, ctl.margin_now))
        cmd = out.command
    return ctl, outs


def test_a_face_near_the_friction_cone_gets_a_margin_on_the_friction():
    # silk (mu 0.35) at +15 deg (tan 0.27): the shaped slip ratio is 13.3; 1.2 x it is
    # the ratio of mu 0.336, a 4 % margin in friction. The law asks at least the shaped
    # ratio of mu 0.35 / 1.1 (21.6)
    p = PhaseParams()
    a = math.radians(15)
    ctl, outs = _lift(a)
    assert ctl.report().outcome == RELEASED
    floor = shape_ratio((1 + p.taper_friction_margin) / SILK_MU, a, 1e9)
    grip_only = (1 + p.safety_margin) * shape_ratio(1 / SILK_MU, a, p.max_ratio)
    assert floor > 1.3 * grip_only
    load = [o for o in outs if o.phase == LOADING][-1]
    assert load.force_ratio == pytest.approx((floor, floor))
    # ... kept through the hold's margin search (the grip margin decays toward 0.05)
    hold = [o for o in outs if o.phase == HOLD]
    assert hold and min(min(o.force_ratio) for o in hold) == pytest.approx(floor)


def test_the_hold_keeps_the_friction_margin_after_its_search():
    p = PhaseParams()
    a = math.radians(15)
    ctl, outs = _lift(a, hold_s=2.5)
    # the search brought the grip margin below the friction margin
    assert min(m for ph, m in ctl.margins if ph == HOLD) < p.taper_friction_margin
    floor = shape_ratio((1 + p.taper_friction_margin) / SILK_MU, a, 1e9)
    assert min(o.force_ratio[0] for o in outs if o.phase == HOLD) == pytest.approx(floor)


@pytest.mark.parametrize("deg", [0.0, -15.0])
def test_flat_and_widening_faces_keep_the_grip_margin(deg):
    p = PhaseParams()
    a = math.radians(deg)
    ctl, outs = _lift(a)
    load = [o for o in outs if o.phase == LOADING][-1]
    want = (1 + p.safety_margin) * shape_ratio(1 / SILK_MU, a, p.max_ratio)
    assert load.force_ratio == pytest.approx((want, want))


def test_the_law_and_its_inverse():
    a = math.radians(15)
    for sr in (1.5, 2.0, 2.9):
        for m in (0.05, 0.2):
            r = law_ratio(sr, a, m, 0.1, 1e9, 1e9)
            assert law_flat_ratio(r, a, m, 0.1) == pytest.approx(sr)
            assert law_ratio(sr, a, m, 0.0, 1e9, 1e9) == pytest.approx(
                (1 + m) * shape_ratio(sr, a, 1e9))
    # the floor never passes the shaped cap (with the larger margin)
    assert law_ratio(3.0, a, 0.2, 0.1, 10.0, 20.0) == pytest.approx(12.0)
    assert law_ratio(3.0, a, 0.05, 0.1, 10.0, 20.0) == pytest.approx(11.0)


def _g(mu: float, a: float) -> float:
    """Load per N of grip a face of friction mu at surface angle a carries (§4.4)."""
    c, s = math.cos(a), math.sin(a)
    return (mu * c - s) / (c + mu * s)


def _observe_sliding(tick: int, cmd, state: dict, a: float, mu_d: float,
                     spikes: bool = True) -> Observation:
    """A taper whose pads slide at mu_d while the load asked exceeds what mu_d carries.

    Each digit carries min(its commanded load, grip x g(mu_d)); a digit carrying less
    than commanded slides up the face (the slip estimate reads 1, its wrench the sliding
    friction in the face's frame: T/N = mu_d) at the excess over its actuator's damping
    (10 N s/m, docs/SIM.md) until the end of its 30 mm travel, where what it carries no
    longer rises (the stop takes the actuator's push); the object rides with the
    digits once they carry its weight, the table takes it when the arm is back down.
    """
    state["z"] += cmd.arm_velocity_mps[2] * 0.01
    fn = cmd.grip_force_n if tick >= 3 and cmd.grip_force_n > 0.01 else 0.0
    asked = (cmd.load_force_thumb_n, cmd.load_force_finger_n)
    carried = [min(max(lf, 0.0), fn * _g(mu_d, a)) for lf in asked]
    for j in range(2):
        if state["travel"][j] >= 0.03:
            carried[j] = min(carried[j], state["at_stop"][j])
        else:
            state["travel"][j] += max(asked[j] - carried[j], 0.0) / 10.0 * 0.01
            state["at_stop"][j] = carried[j]
    if sum(carried) >= state["w"]:
        state["lifted"] = state["ever"] = True
    if state["lifted"] and state["z"] <= 1e-4 and cmd.arm_velocity_mps[2] < 0:
        state["lifted"], state["w"] = False, 0.3 * state["w"]
    if state["lifted"]:
        carried = [min(c, state["w"] / 2) for c in carried]
    digits = {}
    for j, d in enumerate(DIGITS):
        normal = np.zeros((10, 2, 2), np.float32)
        normal[:, 0, 0] = fn
        block = TaxelBlock(d, tick, tick * 0.01, 1e-3, 1e-3, normal, normal * 0, normal * 0)
        sliding = fn > 0 and carried[j] < asked[j] - 1e-9
        wrench = pad_wrench(d, fn, carried[j])
        digits[d] = DigitSense(block, UNITS, TOUCH_SPIKES if fn > 0 and spikes else NO_SPIKES,
                               wrench, 1.0 if sliding else 0.0, sliding)
    return Observation(tick, (tick + 1) * 0.01, digits)


def test_the_wrench_in_the_faces_frame_reads_the_sliding_friction():
    a = math.radians(15)
    for mu in (0.3, 0.5):
        hf = 10.0
        vf = hf * _g(mu, a)
        for j, sign in ((0, -1.0), (1, 1.0)):
            assert face_friction(np.array([0.0, sign * hf, -vf]), a, j) == \
                pytest.approx(mu)
    assert face_friction(np.array([0.0, -10.0, 0.0]), 0.0, 0) == pytest.approx(0.0)
    assert math.isnan(face_friction(None, a, 0))
    assert math.isnan(face_friction(np.zeros(3), a, 1))


def test_pads_sliding_up_a_taper_stop_at_the_ratio_of_their_sliding_friction():
    # silk at +15 deg once broken loose: mu_d 0.30 carries 0.030 N per N of grip (a
    # ratio of 33.7), beyond 1.2 x max_ratio (24): the probes find the pads sliding; the
    # ratio of the friction their wrenches read stops them and the box is lifted
    a = math.radians(15)
    p = PhaseParams()
    ctl = PhaseController(p)
    pc = ObjectPercept("box", "silk", (0.05, 0.04, 0.08), a, (0.0, 0.0, 0.04))
    cmd = ctl.start(LiftGoal(target_height_m=0.02, hold_duration_s=3.0), pc, MemoryPrior())
    state = {"z": 0.0, "lifted": False, "ever": False, "w": 2.0, "travel": [0.0, 0.0],
             "at_stop": [0.0, 0.0]}
    outs = []
    for k in range(2000):
        if ctl.done:
            break
        obs = _observe_sliding(k, cmd, state, a, 0.30)
        if ctl.preload.window is not None and k == ctl.preload.window[1]:
            obs = Observation(obs.tick, obs.t, obs.digits,
                              {"thumb": SILK_MU, "finger": SILK_MU})
        out = ctl.step(obs)
        outs.append(out)
        cmd = out.command
    rep = ctl.report()
    assert rep.outcome == RELEASED, rep.reason
    # the box did leave the table (without the rule: the pads reached the end of their
    # travel, the load stopped following the command there and read as a lift-off)
    assert state["ever"]
    assert max(state["travel"]) < 0.01                   # stopped well before the end
    assert rep.metrics["probe_slips"] >= 1
    assert rep.metrics["mu_slide"] == pytest.approx([0.30, 0.30], rel=1e-3)
    kinetic = shape_ratio(1 / 0.30, a, 1e9)
    assert kinetic > (1 + p.safety_margin) * p.max_ratio
    hold = [o for o in outs if o.phase == HOLD]
    # the whole hold keeps the friction margin over the kinetic ratio, after the margin
    # search too (at the bare kinetic ratio a pad creeps on)
    assert hold and min(min(o.force_ratio) for o in hold) >= \
        (1 + p.taper_friction_margin) * kinetic * (1 - 1e-9)


def test_an_impaired_stream_s_slip_share_measures_no_sliding_friction():
    """The probe's "sliding whole" reads the slip estimate: on a stream the afferent check
    finds incomplete (type I silent) that share is no evidence and sets no kinetic floor."""
    a = math.radians(15)
    ctl = PhaseController(PhaseParams())
    pc = ObjectPercept("box", "silk", (0.05, 0.04, 0.08), a, (0.0, 0.0, 0.04))
    cmd = ctl.start(LiftGoal(target_height_m=0.02, hold_duration_s=0.5), pc, MemoryPrior())
    state = {"z": 0.0, "lifted": False, "ever": False, "w": 2.0, "travel": [0.0, 0.0],
             "at_stop": [0.0, 0.0]}
    for k in range(2000):
        if ctl.done:
            break
        cmd = ctl.step(_observe_sliding(k, cmd, state, a, 0.30, spikes=False)).command
    rep = ctl.report()
    assert rep.metrics["sensing_faults"] and rep.metrics["probe_slips"] >= 1
    assert all(math.isnan(m) for m in rep.metrics["mu_slide"])
    assert all(d.ratio_kinetic == 0.0 for d in ctl.dig)


@pytest.mark.slow
def test_the_silk_taper_is_lifted_only_with_the_taper_rules():
    from pathlib import Path

    from dexgrip_ros.control.closedloop import run_lift
    from dexgrip_ros.control.scoring import score
    from dexgrip_ros.control.suite import load_suite

    suite = Path(__file__).resolve().parents[3] / "config" / "suites" / "standard.yaml"
    spec = {o.name: o.spec for o in load_suite(suite)[1]}["taper_+15deg_silk"]
    with_margin = score(run_lift(PhaseController(), spec, seed=0).trace)
    # neither the friction margin nor the sliding friction's ratio (main before them)
    old = PhaseParams(taper_friction_margin=0.0, slide_measure_share=2.0)
    without = score(run_lift(PhaseController(old), spec, seed=0).trace)
    assert with_margin["released"] and not with_margin["dropped"]
    assert not with_margin["tilted"]
    assert not without["lifted"]
