"""An in-grasp slide sensed the way a hand can: where the object sits on each pad.

Pure code, no ROS, no simulator: it reads only the fingertip wrenches (the force and
the moment the object exerts on each digit, as a fingertip force/torque sensor gives
them) and the hand's own geometry (the pad radius).

**Where the contact is on the pad.** The wrench's moment about the pad's centre is
r x F, r the contact point. The contact faces the object (r on the pad's sphere of
radius R, r_y of sign -sign(F_y): the thumb pushes +y on the object, the finger -y;
r_x = 0, the faces flat), so the moment's x component tau_x = r_y F_z - r_z F_y gives
the contact's height on the pad (solved on the sphere, r_y = sqrt(R^2 - r_z^2); to
first order r_z = (r_y F_z - tau_x) / F_y). People feel the same thing with the SA-I afferents of
the skin (the object's position on the finger pad); here the taxel grid is centred
on the contact (docs/SIM.md) and cannot show it, the moment can.

**A slide in the grasp.** With a flat face on a spherical pad the contact stays at the
pad's apex while the grasp is stable. When the object rolls in the grasp (about the
horizontal axis along the faces: the two faces tilt the same way, the thumb's contact
runs down its pad and the finger's up, or the reverse) the two contacts move in
*opposite* directions on the pads by R x the roll angle; a taper or a symmetric
shape change moves them the same way, and is not a slide. The detector keeps a
reference of each digit's contact height (set at the start of the steady hold by
:meth:`SlideDetector.start`) and reads per tick

* ``shift_m``: each contact's height change on its pad since the reference;
* ``roll_rad``: the object's roll, (shift_thumb - shift_finger) / (2 R);
* ``load_share``: the thumb's share of the two digits' measured vertical load, and its
  change since the reference (the other cue: one digit carrying the load, the other
  unloading);

and says ``slide`` when the differential shift |shift_thumb - shift_finger| / 2 stays at
or above ``shift_threshold_m`` for ``confirm_ticks``, then again each time it has grown
by another ``step_m``. Why it matters: a face tilted by theta needs the thesis's
shape-adapted ratio (§4.4), and on the rolled object one face is tilted against the
load, so the grip that held the upright object no longer holds it; the roll then runs
away (measured: docs/CONTROL.md, "A drop the controller does not see").
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.errors import UserError

#: The hand's pad radius (m): the fingertip's own geometry (docs/SIM.md, ``SkinConfig``),
#: which a hand knows; not a property of the object.
PAD_RADIUS_M = 0.025


@dataclass(frozen=True)
class SlideParams:
    """The detector's constants (lengths m), with their source."""

    #: the pad's radius: SkinConfig.radius_m (docs/SIM.md)
    pad_radius_m: float = PAD_RADIUS_M
    #: below this normal force (N) a digit's contact height is not read (no contact)
    min_normal_n: float = 0.5
    #: differential contact shift that says the object rolls (m): design. 0.3 mm on a
    #: 25 mm pad is a roll of 0.7 degrees; in the standard suite's holds of objects that
    #: do not roll the differential shift stays below 0.01 mm (the mu 0.25 cup: 0.19 mm;
    #: measured, docs/CONTROL.md), in the soak's drop it passes 0.3 mm 0.35 s before the
    #: object rolls out
    shift_threshold_m: float = 3e-4
    #: ticks the shift must stay at or above the threshold
    confirm_ticks: int = 2
    #: a further slide event each time the differential shift grew by this (m): design
    step_m: float = 3e-4

    def validate(self) -> SlideParams:
        for name, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise UserError(f"slide detector: {name} must be a finite number >= 0, "
                                f"got {v!r}")
        if self.pad_radius_m <= 0:
            raise UserError("slide detector: pad_radius_m must be > 0")
        return self


def contact_height_m(force: Any, torque: Any, radius_m: float = PAD_RADIUS_M,
                     min_normal_n: float = 0.5) -> float | None:
    """Height of the contact point on the pad above the pad's centre (m), from a wrench.

    ``force``, ``torque``: the wrench the object exerts on the digit (world frame, the
    moment about the pad's centre). None when the normal (grip-axis) force is below
    ``min_normal_n``, the wrench is not finite, or the height is beyond the pad's radius
    (no point of the sphere: the object is no longer on the pad's face).
    """
    fy, fz, tx = float(force[1]), float(force[2]), float(torque[0])
    if not (math.isfinite(fy) and math.isfinite(fz) and math.isfinite(tx)) or \
            abs(fy) < min_normal_n:
        return None
    # r = (0, s R cos phi, R sin phi) on the sphere, s = -sign(F_y): tau_x = r_y F_z - r_z F_y
    # reads A cos phi + B sin phi = tau_x / R, A = s F_z, B = -F_y; the root nearest the
    # apex (|phi| < 90 degrees: the pad's face toward the object)
    s = -math.copysign(1.0, fy)
    a, b = s * fz, -fy
    rho = math.hypot(a, b)
    c = tx / (radius_m * rho)
    if abs(c) > 1.0:
        return None      # no point of the sphere (an object wedged on its edges)
    psi = math.atan2(b, a)
    phi = min((psi + math.acos(c), psi - math.acos(c)),
              key=lambda x: abs(math.remainder(x, 2 * math.pi)))
    phi = math.remainder(phi, 2 * math.pi)
    if abs(phi) >= math.pi / 2:
        return None
    return radius_m * math.sin(phi)


@dataclass(frozen=True)
class SlideReading:
    """One tick's reading (see the module docstring); shifts and roll 0 without a reference."""

    height_m: tuple[float | None, float | None]   # thumb, finger: contact height on the pad
    shift_m: tuple[float, float]                  # since the reference
    roll_rad: float
    load_share: float | None                      # the thumb's share of the vertical load
    load_share_change: float                      # since the reference
    slide: bool                                   # a slide event this tick

    @property
    def differential_m(self) -> float:
        """Half the difference of the two contacts' shifts (R x the roll)."""
        return 0.5 * abs(self.shift_m[0] - self.shift_m[1])


class SlideDetector:
    """Contacts' positions on the pads from the wrenches; slide events (module docstring)."""

    def __init__(self, params: SlideParams | None = None) -> None:
        self.params = (params or SlideParams()).validate()
        self.reset()

    def reset(self) -> None:
        """Forget the reference and the events (a new lift)."""
        self.ref: tuple[float, float] | None = None
        self.ref_share: float | None = None
        self.above = 0
        self.next_m = self.params.shift_threshold_m
        self.events = 0
        self.max_differential_m = 0.0
        self.max_roll_rad = 0.0
        self._last: tuple[tuple[float | None, float | None], float | None] = ((None, None),
                                                                              None)

    @property
    def started(self) -> bool:
        return self.ref is not None

    def start(self) -> bool:
        """Take the last tick's contact heights and load share as the reference.

        False (and no reference) when a digit's height could not be read.
        """
        h, share = self._last
        if h[0] is None or h[1] is None:
            return False
        self.ref = (h[0], h[1])
        self.ref_share = share
        return True

    def update(self, wrenches: dict[str, Any]) -> SlideReading:
        """One tick: ``wrenches`` per digit name (objects with ``force``, ``torque``; or None)."""
        p = self.params
        hs, loads = [], []
        for d in DIGITS:
            w = wrenches.get(d)
            if w is None:
                hs.append(None)
                loads.append(math.nan)
                continue
            hs.append(contact_height_m(w.force, w.torque, p.pad_radius_m, p.min_normal_n))
            loads.append(-float(w.force[2]))
        tot = loads[0] + loads[1]
        share = loads[0] / tot if math.isfinite(tot) and tot > 1e-3 else None
        height = (hs[0], hs[1])
        self._last = (height, share)
        if self.ref is None or hs[0] is None or hs[1] is None:
            self.above = 0
            return SlideReading(height, (0.0, 0.0), 0.0, share, 0.0, False)
        shift = (hs[0] - self.ref[0], hs[1] - self.ref[1])
        roll = (shift[0] - shift[1]) / (2.0 * p.pad_radius_m)
        dshare = share - self.ref_share if share is not None and self.ref_share is not None \
            else 0.0
        diff = 0.5 * abs(shift[0] - shift[1])
        self.max_differential_m = max(self.max_differential_m, diff)
        self.max_roll_rad = max(self.max_roll_rad, abs(roll))
        self.above = self.above + 1 if diff >= p.shift_threshold_m else 0
        slide = self.above >= p.confirm_ticks and diff >= self.next_m
        if slide:
            self.events += 1
            self.next_m = diff + p.step_m
        return SlideReading(height, shift, roll, share, dshare, slide)
