"""The simulator's ground truth, apart from what the hand senses (no ROS).

A real hand does not know which taxels touch or slip, where the object is, or
its friction: estimators and controllers must infer those from
:mod:`dexgrip_ros.core.sensing`. The simulator publishes the answers as these
types (``sim/ground_truth/...``, :mod:`dexgrip_ros.topics`) for the recorder,
dataset generation and scoring only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.sensing import Pose, check_finite, check_positive, check_stream
from dexgrip_ros.errors import UserError, finite_number


@dataclass(frozen=True)
class TaxelTruth:
    """Contact truth of one digit's pad, for the samples of one :class:`TaxelBlock`.

    ``contact`` and ``slipping``: bool ``(samples, rows, cols)``, the taxel touches
    the object / its stick anchor moved this step (slip zone); ``slip_share``:
    float ``(samples,)``, slipping share of the contact taxels (0 without contact);
    ``normal_n``: float ``(samples,)``, the contact's total normal force (N);
    ``tangential_n``: float ``(samples, 2)``, its tangential force (N) along the
    pad's x and y axes (the frame of the taxel shear). ``stamp`` is the time of the
    first sample (s). Validated on construction.
    """

    digit: str
    tick: int
    stamp: float
    sample_period_s: float
    contact: np.ndarray
    slipping: np.ndarray
    slip_share: np.ndarray
    normal_n: np.ndarray
    tangential_n: np.ndarray

    def __post_init__(self) -> None:
        shape = check_stream("taxel truth", self.digit, self.tick, self.stamp,
                             self.sample_period_s, self.contact)
        n = shape[0]
        for name, want, dtype in (("contact", shape, bool), ("slipping", shape, bool),
                                  ("slip_share", (n,), np.float32),
                                  ("normal_n", (n,), np.float64),
                                  ("tangential_n", (n, 2), np.float64)):
            a = np.asarray(getattr(self, name), dtype=dtype)
            if a.shape != want:
                raise UserError(f"taxel truth: {name} has shape {a.shape}, expected {want}")
            if dtype is not bool:
                check_finite(a, f"taxel truth: {name}")
            object.__setattr__(self, name, a)
        if self.slip_share.size and (self.slip_share.min() < 0 or self.slip_share.max() > 1):
            raise UserError("taxel truth: slip_share must lie in [0, 1]")

    @property
    def samples(self) -> int:
        return int(self.contact.shape[0])


@dataclass(frozen=True)
class ObjectTruth:
    """The object's true state at the end of a tick and its true properties.

    ``pose``: geometric centre and orientation in the world frame; ``table_contact``:
    the object touches the table; ``table_normal_n``: the table's normal force on it
    (N); ``mu_static`` / ``mu_dynamic``: the friction coefficient of each digit's
    grip face (``DIGITS`` keys); ``mass_kg``: its mass. ``stamp`` in s.
    """

    tick: int
    stamp: float
    pose: Pose
    table_contact: bool
    table_normal_n: float
    mu_static: dict[str, float]
    mu_dynamic: dict[str, float]
    mass_kg: float

    def __post_init__(self) -> None:
        if int(self.tick) < 0:
            raise UserError(f"object truth: tick must be >= 0, got {self.tick}")
        finite_number(self.stamp, "object truth: stamp")
        if not isinstance(self.pose, Pose):
            raise UserError(f"object truth: pose must be a Pose, got {type(self.pose).__name__}")
        object.__setattr__(self, "table_contact", bool(self.table_contact))
        object.__setattr__(self, "table_normal_n",
                           finite_number(self.table_normal_n, "object truth: table_normal_n"))
        for name in ("mu_static", "mu_dynamic"):
            mu = getattr(self, name)
            if sorted(mu) != sorted(DIGITS):
                raise UserError(f"object truth: {name} needs one value per digit "
                                f"({', '.join(DIGITS)}), got {sorted(mu)}")
            object.__setattr__(self, name, {d: check_positive(mu[d], f"object truth: {name}")
                                            for d in DIGITS})
        object.__setattr__(self, "mass_kg", check_positive(self.mass_kg, "object truth: mass_kg"))
