"""The suite's baselines: open-loop lifts on the scripted profile (``control/scripted.py``).

Three controllers implementing :class:`~dexgrip_ros.control.api.Controller`, each the
scripted load and arm schedule (load rises with a minimum-jerk ease, the arm lifts at
0.1 m/s, holds, lowers, the load and then the grip ramp down), differing in the grip:

* :class:`FixedGrip` ``fixed_high``: the industrial way, one high constant grip from
  the approach to the release (:data:`FIXED_HIGH_N`), enough for the heaviest, most
  slippery object of the standard suite; it never drops, at a large safety margin.
* :class:`FixedGrip` ``fixed_low``: one low constant grip (:data:`FIXED_LOW_N`), what a
  gentle hand would use for light, grippy objects; it drops the slippery, heavy ones.
* :class:`Oracle` ``oracle``: the scripted profile with the *true* weight and friction
  (grip = preload + SAFETY x load / mu, the thesis's parallel rise). It is given the
  truth explicitly (:class:`Truth`, by the suite, never from the simulator's topics):
  a baseline of what knowing the object is worth, not a controller of unknown objects.

The fixed-grip baselines are told the object's weight (as an industrial cell is
programmed with its part's payload), never its friction: in this hand the digits
carry the object through their vertical load actuators, so an open-loop schedule that
does not know the weight cannot lift at all (a light guess leaves the object on the
table while the digits slide down their 30 mm travel), and the comparison is about
the grip. Without a told weight they scale the schedule to the weight estimated from
the percept's size times a density (memory's, else the catalogue's for a recognised
material, else :data:`UNKNOWN_DENSITY_KG_M3`).

What they report comes from the hand's sensing only: contact and a drop (both pads'
taxel forces; a drop is both pads losing contact while the arm is up), the weight
carried in the hold (the fingertip wrenches' vertical forces).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dexgrip_ros.control import scripted as sc
from dexgrip_ros.control.api import (
    ABORTED,
    DROPPED,
    NOT_LIFTED,
    RELEASED,
    LiftGoal,
    LiftReport,
    MemoryPrior,
    Observation,
    TickOutput,
)
from dexgrip_ros.control.preload import PreloadParams, contact_force
from dexgrip_ros.core.command import MAX_FORCE_N, GripCommand
from dexgrip_ros.core.constants import DIGITS, GRAVITY_MPS2
from dexgrip_ros.core.sensing import ObjectPercept
from dexgrip_ros.errors import UserError

#: fixed_high's grip (N): 1.2 x the smallest grip holding the suite's worst object
#: (1.0 kg at mu 0.2 on both faces: 9.81 N / (0.2 + 0.2) = 24.5 N).
FIXED_HIGH_N = 30.0
#: fixed_low's grip (N): holds 0.2 kg on mu >= 0.35 (1.96 N / 0.7 = 2.8 N) and no more.
FIXED_LOW_N = 3.0
#: Density assumed for an object of unknown material (kg/m^3): on the low side of
#: the catalogue (wood 600), so the first guess of the weight errs light (thesis §4.2).
UNKNOWN_DENSITY_KG_M3 = 400.0
#: Both pads below this summed normal force count as no contact (preload's contact_n).
CONTACT_N = PreloadParams().contact_n
#: Hold window for the weight measured from the pads' shear (s, scripted schedule).
HOLD_T0, HOLD_T1 = sc.T_HOLD + 0.1, sc.T_REPLACE
#: The replacement's table contact, sensed: the digits carry less than this share of
#: the weight measured in the hold (the table carries the rest); the arm then stops.
TABLE_SHARE = 0.5
#: Longest wait after the schedule's end for the opened digits to leave the object (s).
RELEASE_WAIT_S = 0.5

#: The schedule's phases (the names control/scoring.py scores: "hold" is the static
#: phase whose safety margin counts, "replace" the lowering to the table).
PHASES = ((sc.T_LOAD, "preload"), (sc.T_TRANS, "load"), (sc.T_HOLD, "transitional"),
          (sc.T_REPLACE, "hold"), (sc.T_RELEASE, "replace"),
          (sc.T_RELEASE + sc.UNLOAD_S, "unloading"), (sc.T_END, "release"))


def phase_at(t: float) -> str:
    """The GraspState phase of the scripted schedule at time ``t``."""
    for t_end, name in PHASES:
        if t < t_end:
            return name
    return "release"


def weight_from_percept(percept: ObjectPercept, prior: MemoryPrior,
                        catalogue: dict[str, float] | None = None) -> float:
    """Weight (N) from the percept's size and a density (memory, catalogue, or a low guess)."""
    if prior.density_kg_m3 is not None:
        rho = prior.density_kg_m3
    elif catalogue and percept.material in catalogue:
        rho = catalogue[percept.material]
    else:
        rho = UNKNOWN_DENSITY_KG_M3
    sx, sy, sz = percept.size_m
    return float(rho * sx * sy * sz * GRAVITY_MPS2)


def catalogue_densities() -> dict[str, float]:
    """Density of each catalogue material (what vision's material name implies)."""
    from dexgrip_ros.core.materials import load_materials

    return {name: m.density_kg_m3 for name, m in load_materials().items()}


@dataclass(frozen=True)
class Truth:
    """What the oracle is told: the object's true mass and friction per face (min used)."""

    mass_kg: float
    mu_static: float
    mu_dynamic: float

    def validate(self) -> Truth:
        for name in ("mass_kg", "mu_static", "mu_dynamic"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise UserError(f"oracle truth: {name} must be a finite number > 0, got {v!r}")
        return self


def truth_of(spec) -> Truth:
    """What a baseline may be told of ``spec`` (an ObjectSpec): mass, the lower face's mu."""
    mats = spec.face_materials.values()
    return Truth(spec.mass, min(m.mu_static for m in mats), min(m.mu_dynamic for m in mats))


class ScriptedBaseline:
    """The scripted schedule with a grip rule (subclasses); see the module docstring."""

    name = "scripted"

    def __init__(self, catalogue: dict[str, float] | None = None) -> None:
        self._catalogue = catalogue
        self._done = False
        self._report: LiftReport | None = None

    # -- the grip rule ---------------------------------------------------------
    def _profile(self, percept: ObjectPercept, prior: MemoryPrior) -> tuple[float, float, float]:
        """(weight N, mu_static, mu_dynamic) the schedule is scaled to."""
        raise NotImplementedError

    def _grip(self, t: float, profile_gf: float) -> float:
        """The grip of time ``t`` given the scripted profile's grip there."""
        return profile_gf

    # -- Controller --------------------------------------------------------------
    def start(self, goal: LiftGoal, percept: ObjectPercept, prior: MemoryPrior) -> GripCommand:
        goal.validate()
        self.goal = goal
        self.tick_s = 0.01
        self.params = self._profile(percept, prior)
        self._done = False
        self._report = None
        self.phases: list[str] = []
        self.peak_gf = 0.0
        self.t_contact = math.nan
        self.in_contact = False
        self.was_in_contact = False
        self.dropped_at = math.nan
        self.held = False
        self.table_sensed = False
        self.hold_load: list[float] = []
        self.max_slip = 0.0
        self.slip_events = 0
        self.t = 0.0
        self.abort_reason = ""
        return self._command(0.0)

    def _command(self, t: float) -> GripCommand:
        cmd = sc.lift_command(t, None, params=self.params)  # type: ignore[arg-type]
        cmd.grip_force_n = min(max(self._grip(t, cmd.grip_force_n), 0.0), MAX_FORCE_N)
        if self.table_sensed and cmd.arm_velocity_mps[2] < 0.0:
            # the table carries the object: lowering further would drive it into the table
            cmd.arm_velocity_mps = (0.0, 0.0, 0.0)
        # the arm's hold translation (goal.destination_m) over the static phase and back
        # is not part of the scripted schedule; the lift's height is the schedule's
        self.peak_gf = max(self.peak_gf, cmd.grip_force_n)
        phase = phase_at(t)
        if not self.phases or self.phases[-1] != phase:
            self.phases.append(phase)
        return cmd

    def step(self, obs: Observation) -> TickOutput:
        first = obs.digits[DIGITS[0]].taxels
        self.tick_s = first.samples * first.sample_period_s
        t_now = (obs.tick + 1) * self.tick_s            # end of the tick just sensed
        self.t = t_now
        forces = {d: contact_force(obs.digits[d].taxels) for d in DIGITS}
        touching = all(f > CONTACT_N for f in forces.values())
        events: list[str] = []
        if touching and not self.was_in_contact:
            self.t_contact = t_now
            events.append("contact")
        arm_up = sc.T_TRANS + 0.05 <= t_now <= sc.T_LOWERED
        if self.was_in_contact and not any(f > CONTACT_N for f in forces.values()) and arm_up \
                and math.isnan(self.dropped_at):
            self.dropped_at = t_now
            events.append("drop")
        self.was_in_contact = self.was_in_contact or touching
        self.in_contact = touching
        if touching and HOLD_T0 <= t_now < HOLD_T1:
            self.held = True      # both pads on the object with the arm up: it was lifted
        wrenches = [obs.digits[d].wrench for d in DIGITS]
        if all(w is not None for w in wrenches):
            # the weight the digits carry: the vertical forces of the object on them
            carried = abs(sum(float(w.force[2]) for w in wrenches))
            if HOLD_T0 <= t_now < HOLD_T1:
                self.hold_load.append(carried)
            elif t_now >= sc.T_REPLACE and self.hold_load and not self.table_sensed \
                    and carried < TABLE_SHARE * self._weight():
                self.table_sensed = True      # the table took the weight over
                events.append("table_contact")
        for d in DIGITS:
            s = obs.digits[d]
            self.max_slip = max(self.max_slip, float(s.slip_share))
            if s.slip_onset:
                self.slip_events += 1
                events.append(f"slip_{d}")
        next_t = t_now                       # tick k+1 starts where tick k ended
        cmd = self._command(next_t)
        # the schedule ends at T_END; the hand then waits (grip 0: the digits open) until
        # neither pad touches, at most RELEASE_WAIT_S longer
        open_hand = not any(f > CONTACT_N for f in forces.values())
        if (next_t >= sc.T_END and open_hand) or next_t >= sc.T_END + RELEASE_WAIT_S \
                or not math.isnan(self.dropped_at):
            self._finish()
        lf = cmd.load_force_thumb_n + cmd.load_force_finger_n
        ratio = cmd.grip_force_n / lf if lf > 1e-6 else math.nan
        return TickOutput(command=cmd, phase=phase_at(next_t) if not self._done else "done",
                          events=events, force_ratio=(ratio, ratio),
                          estimated_weight_n=self._weight())

    def _weight(self) -> float:
        return float(np.median(self.hold_load)) if self.hold_load else math.nan

    def _finish(self, outcome: str | None = None, reason: str = "") -> None:
        lifted = self.held or not math.isnan(self.dropped_at)
        if outcome is None:
            if not math.isnan(self.dropped_at):
                outcome, reason = DROPPED, f"contact lost at t = {self.dropped_at:.2f} s"
            elif not self.was_in_contact:
                outcome, reason = NOT_LIFTED, "no contact"
            elif self.in_contact:
                outcome, reason = ABORTED, "the digits did not leave the object after the release"
            else:
                outcome = RELEASED
        self._done = True
        self._report = LiftReport(
            outcome=outcome, reason=reason, lifted=lifted,
            released=outcome == RELEASED, duration_s=self.t,
            time_to_liftoff_s=math.nan, peak_grip_force_n=self.peak_gf,
            max_slip_share=self.max_slip, slip_events=self.slip_events,
            estimated_weight_n=self._weight(), friction=(math.nan, math.nan),
            phases=list(self.phases) + ["done"], memory=None, last_object=None,
            metrics={"controller": self.name, "schedule_weight_n": self.params[0],
                     "schedule_mu": self.params[1]})

    @property
    def done(self) -> bool:
        return self._done

    def abort(self, reason: str) -> GripCommand:
        """Keep the grip the schedule has now (never less than the preload), stop the arm."""
        if not hasattr(self, "params"):          # never started: nothing to keep
            self._report = LiftReport(outcome=ABORTED, reason=reason)
            self._done = True
            return GripCommand()
        cmd = self._command(self.t)
        cmd.grip_force_n = max(cmd.grip_force_n, sc.PRELOAD_N)
        cmd.arm_velocity_mps = (0.0, 0.0, 0.0)
        if not self._done:
            self._finish(ABORTED, reason)
        return cmd

    def report(self) -> LiftReport:
        if self._report is None:
            self._finish(ABORTED, "the lift did not finish")
        assert self._report is not None
        return self._report


class FixedGrip(ScriptedBaseline):
    """One constant grip from the approach to the release (``fixed_high``/``fixed_low``)."""

    def __init__(self, grip_n: float, name: str, catalogue: dict[str, float] | None = None,
                 mass_kg: float | None = None):
        super().__init__(catalogue)
        if mass_kg is not None and not (math.isfinite(mass_kg) and mass_kg > 0.0):
            raise UserError(f"{name}: the told mass must be > 0 kg, got {mass_kg!r}")
        self.mass_kg = mass_kg
        if not (math.isfinite(grip_n) and sc.PRELOAD_N <= grip_n <= MAX_FORCE_N):
            raise UserError(f"{name}: grip must be in [{sc.PRELOAD_N:g}, {MAX_FORCE_N:g}] N, "
                            f"got {grip_n!r}")
        self.grip_n = float(grip_n)
        self.name = name

    def _profile(self, percept, prior):
        if self.mass_kg is not None:
            return (self.mass_kg * GRAVITY_MPS2, 1.0, 1.0)
        if self._catalogue is None:
            self._catalogue = catalogue_densities()
        return (weight_from_percept(percept, prior, self._catalogue), 1.0, 1.0)

    def _grip(self, t: float, profile_gf: float) -> float:
        # the approach closes at the preload; the constant grip is reached by T_LOAD
        # (minimum-jerk), kept to the end of the unloading, then ramped down as scripted
        if t < sc.T_RELEASE + sc.UNLOAD_S:
            return sc.PRELOAD_N + (self.grip_n - sc.PRELOAD_N) * sc._ease(t, 0.1, sc.T_LOAD)
        end = sc.T_RELEASE + sc.UNLOAD_S
        return self.grip_n * (1.0 - sc._ease(t, end, end + sc.UNGRIP_S))


class Oracle(ScriptedBaseline):
    """The scripted profile told the true weight and friction (a baseline, named so)."""

    name = "oracle"

    def __init__(self, truth: Truth, catalogue: dict[str, float] | None = None) -> None:
        super().__init__(catalogue)
        self.truth = truth.validate()

    def _profile(self, percept, prior):
        t = self.truth
        return (t.mass_kg * GRAVITY_MPS2, t.mu_static, t.mu_dynamic)


def fixed_high(mass_kg: float | None = None) -> FixedGrip:
    """The industrial baseline: FIXED_HIGH_N from contact to release."""
    return FixedGrip(FIXED_HIGH_N, "fixed_high", mass_kg=mass_kg)


def fixed_low(mass_kg: float | None = None) -> FixedGrip:
    """The gentle baseline: FIXED_LOW_N from contact to release."""
    return FixedGrip(FIXED_LOW_N, "fixed_low", mass_kg=mass_kg)
