"""The preload of a grasp (thesis Algorithm 3): close, touch, press to a significant deformation.

One profile for everything that grasps: the phase controller runs it, the in-grasp
friction dataset is generated through it, and the estimator node times its friction
window with the same contact test. Because they share this module, the network is
trained on exactly the pressing the controller performs.

The profile, in control ticks (each a held :class:`~dexgrip_ros.core.command.GripCommand`):

1. *approach*: the digits close with ``approach_n`` of grip until **both** digits
   touch (:func:`in_contact`: the summed normal force of the tick's last sample above
   ``contact_n``; the grip is common to both digits, so the press starts when both
   touch). No contact within ``timeout_s``: nothing to grasp (``failed``).
2. *ramp*: the grip rises linearly, one step per tick, from ``approach_n`` to
   ``peak_n`` over ``ramp_s``. Why so deep: the friction signature of a curved pad is
   a large-indentation effect; at the 0.5-2 N of a light grasp the central-line shear
   is the same for every mu (full stick, docs/ESTIMATION.md "The press depth"), at
   6 N it spreads 0.05-0.33 N over mu 0.1-1.3. ``peak_n`` = 6 N is the thesis press's
   force (2.5 mm into the 25 mm pad), reached in 100 ms as its 100 increments.
3. *window*: the friction window is the ramp plus ``settle_s`` at the peak; its FA-I
   spikes are the friction estimator's input. When it ends the preload is ``done`` and
   the caller sets the grip for loading (from the estimate).

Tick bookkeeping (lockstep): the sensing of tick k answers the command of tick k.
:meth:`Preload.update` takes the sensing of tick k and returns the grip for tick k+1.
If both digits are first seen in contact at tick c, the ramp's commands are ticks
c+1 .. c+R and the window is ticks c+1 .. c+W (``ramp_ticks``, ``window_ticks``);
:meth:`PreloadWindow.observe` reaches the same ticks from the taxels alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass

from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.sensing import TaxelBlock
from dexgrip_ros.errors import UserError

APPROACH, RAMP, WINDOW, DONE, FAILED = "approach", "ramp", "window", "done", "failed"


@dataclass(frozen=True)
class PreloadParams:
    """The preload's constants (N, s); see the module docstring for their sources."""

    #: grip while closing: slow enough to touch softly (the pads reach about
    #: approach_n / 10 N s/m of actuator damping = 5 cm/s), enough to overcome nothing
    approach_n: float = 0.5
    #: summed normal force of a digit's last sample that counts as contact: 10x the
    #: noise of a 19 x 19 pad's sum (361 taxels x 0.2 mN, about 4 mN rms)
    contact_n: float = 0.05
    #: grip at the end of the ramp: the thesis press's 6.16 N (2.5 mm of indentation)
    peak_n: float = 6.0
    #: ramp duration: the thesis press's 100 increments of 1 ms
    ramp_s: float = 0.10
    #: time held at peak_n after the ramp, still inside the friction window
    settle_s: float = 0.02
    #: no contact of both digits within this time of the first command: failed
    timeout_s: float = 1.0
    #: control tick (s): commands change once a tick
    tick_s: float = 0.010

    def validate(self) -> PreloadParams:
        for name, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise UserError(f"preload: {name} must be a finite number >= 0, got {v!r}")
        if not 0.0 < self.approach_n < self.peak_n:
            raise UserError(f"preload: need 0 < approach_n < peak_n, got {self.approach_n:g}"
                            f" and {self.peak_n:g} N")
        if self.tick_s <= 0.0 or self.ramp_s < self.tick_s:
            raise UserError(f"preload: ramp_s ({self.ramp_s:g} s) must span at least one "
                            f"tick ({self.tick_s:g} s)")
        if self.contact_n <= 0.0:
            raise UserError("preload: contact_n must be > 0")
        return self

    @property
    def ramp_ticks(self) -> int:
        """Ticks of the ramp (R): the grip reaches peak_n in the R-th tick after contact."""
        return max(1, int(round(self.ramp_s / self.tick_s)))

    @property
    def window_ticks(self) -> int:
        """Ticks of the friction window (W), from the first tick after contact."""
        return self.ramp_ticks + int(round(self.settle_s / self.tick_s))

    @property
    def timeout_ticks(self) -> int:
        return max(1, int(round(self.timeout_s / self.tick_s)))

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def contact_force(block: TaxelBlock) -> float:
    """Summed normal force (N) of the block's last sample: what the pad presses with."""
    return float(block.normal_n[-1].sum(dtype="float64"))


def in_contact(block: TaxelBlock, params: PreloadParams) -> bool:
    """Whether the digit touches the object at the block's end (from its taxels alone)."""
    return contact_force(block) > params.contact_n


def ramp_grip(i: int, params: PreloadParams) -> float:
    """Grip of the i-th tick after contact (i = 1 .. R rises to peak_n, then stays)."""
    R = params.ramp_ticks
    share = min(max(i, 0), R) / R
    return params.approach_n + (params.peak_n - params.approach_n) * share


class Preload:
    """The preload of one grasp: feed every tick's sensing, get the next tick's grip.

    ``state`` goes approach -> ramp -> window -> done (or failed); ``contact_tick`` is
    the tick c at which both digits were first seen in contact, ``window`` the ticks
    (first, last) of the friction window once known.
    """

    def __init__(self, params: PreloadParams | None = None) -> None:
        self.params = (params or PreloadParams()).validate()
        self.state = APPROACH
        self.contact_tick: int | None = None

    def first_command(self) -> float:
        """Grip for tick 0."""
        return self.params.approach_n

    @property
    def window(self) -> tuple[int, int] | None:
        if self.contact_tick is None:
            return None
        return (self.contact_tick + 1, self.contact_tick + self.params.window_ticks)

    @property
    def finished(self) -> bool:
        return self.state in (DONE, FAILED)

    def update(self, tick: int, taxels: Mapping[str, TaxelBlock]) -> float:
        """Take the sensing of ``tick`` (both digits' taxel blocks); the grip for tick+1."""
        p = self.params
        if self.state == APPROACH:
            if all(in_contact(taxels[d], p) for d in DIGITS):
                self.contact_tick = tick
                self.state = RAMP
            elif tick + 1 >= p.timeout_ticks:
                self.state = FAILED
                return p.approach_n
            else:
                return p.approach_n
        i = tick + 1 - self.contact_tick          # the next tick's index after contact
        if i > p.ramp_ticks:
            self.state = WINDOW
        if tick >= self.contact_tick + p.window_ticks:
            self.state = DONE
        return ramp_grip(i, p)


class PreloadWindow:
    """The friction window's ticks as the estimator sees them: from taxels only.

    :meth:`observe` takes both digits' blocks of a tick (in tick order) and returns
    True once, at the tick that ends the window (c + W), when the window's spikes are
    complete. :meth:`reset` on a scene reset. It never sees the commands: it agrees
    with :class:`Preload` because both start at the first tick with both digits in
    contact.
    """

    def __init__(self, params: PreloadParams | None = None) -> None:
        self.params = (params or PreloadParams()).validate()
        self.reset()

    def reset(self) -> None:
        self.contact_tick: int | None = None
        self.reported = False

    @property
    def window(self) -> tuple[int, int] | None:
        if self.contact_tick is None:
            return None
        return (self.contact_tick + 1, self.contact_tick + self.params.window_ticks)

    def observe(self, tick: int, taxels: Mapping[str, TaxelBlock]) -> bool:
        if self.contact_tick is None:
            if all(in_contact(taxels[d], self.params) for d in DIGITS):
                self.contact_tick = tick
            return False
        if not self.reported and tick >= self.contact_tick + self.params.window_ticks:
            self.reported = True
            return True
        return False
