"""Estimates and the grasp state as plain values (no ROS): what the estimator and
controller nodes publish, :mod:`dexgrip_ros.msgconv` turns them into messages.

- :class:`SlipEstimate`     one digit's estimated slipping share of one tick
- :class:`FrictionEstimate` one digit's friction estimate at the end of the preload
- :class:`GraspState`       the controller's state of one tick
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dexgrip_ros.core.sensing import check_digit
from dexgrip_ros.errors import UserError, finite_number


def _tick(tick: int, what: str) -> int:
    if int(tick) < 0:
        raise UserError(f"{what}: tick must be >= 0, got {tick}")
    return int(tick)


def _nan_or_positive(v: float, what: str) -> float:
    v = float(v)
    if math.isnan(v):
        return v
    if not (math.isfinite(v) and v > 0.0):
        raise UserError(f"{what} must be > 0 (or NaN for none), got {v!r}")
    return v


@dataclass(frozen=True)
class SlipEstimate:
    """Estimated slipping share of a digit's contact in tick ``tick`` (SlipEstimate.msg)."""

    digit: str
    tick: int
    stamp: float
    slip_share: float
    contact_taxels: int = 0
    onset: bool = False

    def __post_init__(self) -> None:
        check_digit(self.digit, "slip estimate")
        object.__setattr__(self, "tick", _tick(self.tick, "slip estimate"))
        finite_number(self.stamp, "slip estimate: stamp")
        s = finite_number(self.slip_share, "slip estimate: slip_share")
        if not 0.0 <= s <= 1.0:
            raise UserError(f"slip estimate: slip_share must be in [0, 1], got {s:g}")
        if int(self.contact_taxels) < 0:
            raise UserError(f"slip estimate: contact_taxels must be >= 0, got "
                            f"{self.contact_taxels}")


@dataclass(frozen=True)
class FrictionEstimate:
    """A digit's friction at the end of the preload window (FrictionEstimate.msg).

    ``mu`` the network's estimate, ``force_ratio`` = 1/mu, ``mu_memory`` memory's value
    (NaN if none), ``mu_fused`` k*network + (1-k)*memory.
    """

    digit: str
    tick: int
    stamp: float
    mu: float
    force_ratio: float
    mu_memory: float = math.nan
    mu_fused: float = math.nan

    def __post_init__(self) -> None:
        check_digit(self.digit, "friction estimate")
        object.__setattr__(self, "tick", _tick(self.tick, "friction estimate"))
        finite_number(self.stamp, "friction estimate: stamp")
        for name in ("mu", "force_ratio"):
            v = finite_number(getattr(self, name), f"friction estimate: {name}")
            if v <= 0.0:
                raise UserError(f"friction estimate: {name} must be > 0, got {v:g}")
        for name in ("mu_memory", "mu_fused"):
            _nan_or_positive(getattr(self, name), f"friction estimate: {name}")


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
