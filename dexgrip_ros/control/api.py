"""What a lift controller sees, answers and reports: the contract of every controller.

The phase controller (``control/phase.py``), the fixed-force baselines and the oracle
(``control/baselines.py``) all implement :class:`Controller`; the controller node,
the in-process closed loop (``control/closedloop.py``), the suite and the tests drive
any of them the same way::

    cmd = ctl.start(goal, percept, prior)      # the command of tick 0
    while not ctl.done:
        out = ctl.step(observation_of_tick_k)  # out.command is the command of tick k+1
    report = ctl.report()                      # outcome, metrics, what to remember

An :class:`Observation` holds only what a real hand has: each digit's taxel forces,
spikes, fingertip wrench and the estimators' outputs, plus the vision percept and
memory given at the start. Simulator ground truth (slip flags, pose, true mu) never
enters a controller; scoring reads it separately (``control/scoring.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.sensing import ObjectPercept, TaxelBlock, UnitTable, Wrench
from dexgrip_ros.errors import UserError

#: Highest lift the controller accepts (m): the Cartesian arm has no end stop, so
#: this is the design reach of the model arm above the table, a hand-span.
MAX_LIFT_HEIGHT_M = 0.10
#: Largest horizontal translation during the hold (m), per axis.
MAX_DESTINATION_M = 0.1
#: Longest hold (s).
MAX_HOLD_S = 60.0

# Outcomes of a lift (Lift.action result.outcome).
RELEASED = "released"       # lifted, held, replaced and released
DROPPED = "dropped"         # contact lost while the object was off the table
NOT_LIFTED = "not_lifted"   # the object never left the table (too heavy, no contact)
ABORTED = "aborted"         # stopped on a fault (stalled streams, cancel); grip kept
REJECTED = "rejected"       # the goal was refused before the first tick


@dataclass(frozen=True)
class LiftGoal:
    """A lift: up to ``target_height_m``, a hold, back down, release.

    The hold lasts ``hold_duration_s`` and moves the object by ``destination_m``
    horizontally (the static phase's translation); then replace and release.
    """

    target_height_m: float = 0.02
    hold_duration_s: float = 2.0
    destination_m: tuple[float, float] = (0.0, 0.0)

    def validate(self) -> LiftGoal:
        """The goal if it can be served; else UserError with the one-line reason."""
        h, t = self.target_height_m, self.hold_duration_s
        if not (isinstance(h, (int, float)) and math.isfinite(h)) or not 0.0 < h <= \
                MAX_LIFT_HEIGHT_M:
            raise UserError(f"target_height_m must be in (0, {MAX_LIFT_HEIGHT_M:g}] m, "
                            f"got {h!r}")
        if not (isinstance(t, (int, float)) and math.isfinite(t)) or not 0.0 <= t <= \
                MAX_HOLD_S:
            raise UserError(f"hold_duration_s must be in [0, {MAX_HOLD_S:g}] s, got {t!r}")
        d = tuple(self.destination_m)
        if len(d) != 2 or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in d):
            raise UserError(f"destination_m must be 2 finite numbers, got {self.destination_m!r}")
        if max(abs(x) for x in d) > MAX_DESTINATION_M:
            raise UserError(f"destination {d} m is out of reach (within +-{MAX_DESTINATION_M:g}"
                            " m per axis)")
        return self


@dataclass(frozen=True)
class MemoryPrior:
    """What memory knows before the lift (``None`` fields: nothing stored).

    ``material``: the long-term record of the percept's material (density kg/m^3,
    force_ratio = GF/LF at slip, friction mu) when the material is known and stored;
    ``last_*``: the short-term memory of the last object, used when its visual_id
    matches the percept's (thesis §4.8.1).
    """

    density_kg_m3: float | None = None
    force_ratio: float | None = None
    friction: float | None = None
    lift_count: int = 0
    last_visual_id: str | None = None
    last_force_ratio: tuple[float, float] | None = None   # thumb, finger
    last_weight_n: float | None = None

    @classmethod
    def from_memory(cls, record: Any = None, last: Any = None) -> MemoryPrior:
        """The prior from memory's record of the material and its last object.

        ``record``: a :class:`dexgrip_ros.memory.MaterialRecord` (None: the material is
        unknown or not stored); ``last``: a :class:`dexgrip_ros.memory.LastObject` or None.
        What controller_node builds from memory_node's two lookups, and the in-process
        suites from a MemoryStore.
        """
        kw: dict[str, Any] = {}
        if record is not None:
            kw.update(density_kg_m3=record.density_kg_m3, force_ratio=record.force_ratio,
                      friction=record.friction, lift_count=int(record.lift_count))
        if last is not None:
            kw.update(last_visual_id=last.visual_id,
                      last_force_ratio=(last.force_ratio_thumb, last.force_ratio_finger),
                      last_weight_n=last.weight_n)
        return cls(**kw)


@dataclass(frozen=True)
class DigitSense:
    """One digit's sensing in one tick (all from the hand's sensors and estimators)."""

    taxels: TaxelBlock
    units: UnitTable
    spikes: Any                     # core.sensing.SpikeBlock of the tick's bins
    wrench: Wrench | None = None    # force of the object on the digit (world frame)
    slip_share: float = 0.0         # SlipEstimate.slip_share of the tick
    slip_onset: bool = False        # SlipEstimate.onset of the tick


@dataclass(frozen=True)
class Observation:
    """The sensing of tick ``tick`` (which ran the controller's command of that tick).

    ``t``: sim time at the tick's end (s). ``friction``: the FrictionEstimate mu per
    digit that arrived with this tick (empty on most ticks; once per grasp).
    """

    tick: int
    t: float
    digits: dict[str, DigitSense]
    friction: dict[str, float] = field(default_factory=dict)


@dataclass
class TickOutput:
    """A controller's answer to one tick: the next command and its state (GraspState)."""

    command: GripCommand
    phase: str
    events: list[str] = field(default_factory=list)
    force_ratio: tuple[float, float] = (math.nan, math.nan)   # thumb, finger (GF/LF used)
    estimated_weight_n: float = math.nan


@dataclass
class LiftReport:
    """What a controller knows of its lift at the end (no ground truth in it).

    ``memory``: the observation to store (material, density, force_ratio, friction),
    None when nothing was learned; ``last_object``: the short-term memory entry.
    """

    outcome: str
    reason: str = ""
    lifted: bool = False
    released: bool = False
    duration_s: float = 0.0
    time_to_liftoff_s: float = math.nan
    peak_grip_force_n: float = 0.0
    max_slip_share: float = 0.0
    slip_events: int = 0
    estimated_weight_n: float = math.nan
    friction: tuple[float, float] = (math.nan, math.nan)     # thumb, finger (fused)
    phases: list[str] = field(default_factory=list)
    memory: dict[str, Any] | None = None
    last_object: dict[str, Any] | None = None
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.outcome == RELEASED

    def material_record(self):
        """``memory`` as a MaterialRecord to store (None: nothing learned).

        Raises KeyError, TypeError, ValueError or UserError on a malformed entry.
        """
        if not self.memory:
            return None
        from dexgrip_ros.memory import MaterialRecord

        m = self.memory
        return MaterialRecord(material=str(m["material"]),
                              density_kg_m3=float(m["density_kg_m3"]),
                              force_ratio=float(m["force_ratio"]),
                              friction=float(m["friction"]), lift_count=0, last_update=0.0)

    def last_object_record(self):
        """``last_object`` as a LastObject to store (None: none); errors as above."""
        if not self.last_object:
            return None
        from dexgrip_ros.memory import LastObject

        o = self.last_object
        return LastObject(visual_id=str(o["visual_id"]), material=str(o["material"]),
                          force_ratio_thumb=float(o["force_ratio_thumb"]),
                          force_ratio_finger=float(o["force_ratio_finger"]),
                          weight_n=float(o["weight_n"]), stamp=0.0)


class Controller(Protocol):
    """A lift controller (see the module docstring for the calling sequence)."""

    name: str

    def start(self, goal: LiftGoal, percept: ObjectPercept, prior: MemoryPrior) -> GripCommand:
        """Begin a lift; returns the command of tick 0."""
        ...

    def step(self, obs: Observation) -> TickOutput:
        """The sensing of tick k in; the command of tick k+1 and the state out."""
        ...

    @property
    def done(self) -> bool:
        """True once the lift has ended (released, dropped, aborted...)."""
        ...

    def abort(self, reason: str) -> GripCommand:
        """Stop on a fault: keep a safe grip (never open), end with ABORTED."""
        ...

    def report(self) -> LiftReport:
        ...
