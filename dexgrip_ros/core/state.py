"""The controller's grasp state as a plain value (no ROS).

What controller_node publishes on ``controller/state`` each tick;
:mod:`dexgrip_ros.msgconv` turns it into GraspState. (The estimators' values are in
:mod:`dexgrip_ros.core.estimates`.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dexgrip_ros.errors import UserError, finite_number


def _tick(tick: int, what: str) -> int:
    if int(tick) < 0:
        raise UserError(f"{what}: tick must be >= 0, got {tick}")
    return int(tick)


@dataclass(frozen=True)
class GraspState:
    """The controller's state answering tick ``tick`` (GraspState.msg)."""

    tick: int
    stamp: float
    phase: str
    grip_force_n: float
    load_force_n: tuple[float, float]          # thumb, finger
    force_ratio: tuple[float, float] = (math.nan, math.nan)   # thumb, finger
    estimated_weight_n: float = math.nan
    events: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        object.__setattr__(self, "tick", _tick(self.tick, "grasp state"))
        finite_number(self.stamp, "grasp state: stamp")
        if not self.phase:
            raise UserError("grasp state: phase must not be empty")
        finite_number(self.grip_force_n, "grasp state: grip_force_n")
        for v in self.load_force_n:
            finite_number(v, "grasp state: load_force_n")
        object.__setattr__(self, "load_force_n", tuple(float(v) for v in self.load_force_n))
        object.__setattr__(self, "force_ratio", tuple(float(v) for v in self.force_ratio))
        object.__setattr__(self, "events", tuple(str(e) for e in self.events))
