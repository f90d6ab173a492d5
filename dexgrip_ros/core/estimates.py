"""What the estimators report: a digit's slipping share each tick, its friction per grasp.

Shared by the estimation core (``estimation/online.py``), the estimator node, the
controllers and the message conversion (``SlipEstimate``, ``FrictionEstimate``).
Validated on construction, so an estimate that exists is well formed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dexgrip_ros.core.sensing import check_digit
from dexgrip_ros.errors import UserError

#: Largest friction coefficient an estimate may carry: beyond any skin contact
#: (docs/ESTIMATION.md trains on mu <= 1.3).
MU_ESTIMATE_MAX = 10.0


def _tick_stamp(what: str, tick: int, stamp: float) -> None:
    if not 0 <= int(tick) < 2**64:
        raise UserError(f"{what}: tick must be a non-negative integer, got {tick!r}")
    if not (math.isfinite(stamp) and stamp >= 0.0):
        raise UserError(f"{what}: stamp must be a finite time >= 0, got {stamp!r}")


@dataclass(frozen=True)
class SlipEstimate:
    """One digit's estimated slipping share in one tick.

    ``share``: slipping / contact taxels in [0, 1]; ``contact_taxels``: taxels the
    estimator takes to be in contact (by their normal force) in the newest sample;
    ``onset``: the share rose through the estimator's threshold this tick;
    ``stamp``: sim time of the newest sample used (s).
    """

    digit: str
    tick: int
    stamp: float
    share: float
    contact_taxels: int
    onset: bool

    def __post_init__(self) -> None:
        check_digit(self.digit, "slip estimate")
        _tick_stamp("slip estimate", self.tick, self.stamp)
        if not (math.isfinite(self.share) and 0.0 <= self.share <= 1.0):
            raise UserError(f"slip estimate: share must be in [0, 1], got {self.share!r}")
        if not 0 <= int(self.contact_taxels) < 2**32:
            raise UserError(f"slip estimate: contact_taxels out of range: {self.contact_taxels!r}")


@dataclass(frozen=True)
class FrictionEstimate:
    """One digit's friction coefficient, estimated at the end of the preload window.

    ``mu``: the network's estimate (> 0); ``tick``/``stamp``: the window's last tick
    and the sim time of its newest sample.
    """

    digit: str
    tick: int
    stamp: float
    mu: float

    def __post_init__(self) -> None:
        check_digit(self.digit, "friction estimate")
        _tick_stamp("friction estimate", self.tick, self.stamp)
        if not (math.isfinite(self.mu) and 0.0 < self.mu <= MU_ESTIMATE_MAX):
            raise UserError(f"friction estimate: mu must be in (0, {MU_ESTIMATE_MAX:g}], "
                            f"got {self.mu!r}")
