"""Is the spike stream timely and complete? Read from the grasp's own contact (no ROS, no truth).

The estimators (slip share every tick, friction at the preload) are networks trained on
a spike stream aligned with the taxels and carrying every afferent class. A stream that
arrives late, or in which a class is silent, still gives them numbers, but wrong ones
(measured, docs/CONTROL.md "Partial failures the controller senses": with the spikes
two ticks late the friction estimate reads mu 0.6-1.0 for every material, silk's 0.35
and the mu 0.2 blocks' included; with FA-I silent it reads its floor, 0.01, for every
object). A controller cannot read its fault configuration, but its own contact tells it:
the type I afferents (FA-I and SA-I, the fingertip's dense units) fire at every contact
onset (Johansson & Vallbo 1979; Westling & Johansson 1987), and the taxels see the same
contact. So, per digit, from the first tick whose taxels read contact (the preload's own
``contact_n`` test):

* **lag**: the first tick from the contact on whose spike count exceeds the approach's
  (no contact: the sensor's noise) mean count by ``onset_spikes``, minus the contact
  tick. The hand's lag is the smaller of the two digits' (a late stream is late on both;
  a pad whose first contact falls on dead taxels fires a tick later alone). Measured over
  the 43 objects of the standard suite (the first 33 ticks of each lift): 0 on every
  object intact, with 10 % or 30 % dead taxels, doubled noise, FA-I or SA-I silent; 1 and 2
  on every object with the stream one and two ticks late. A digit with no onset yet
  counts the ticks since its contact (at least that late).
* **silent classes**: a class of ``check_classes`` that has units in the digit's table
  and fired no spike from the contact to the check (over the preload's press to 6 N a
  healthy FA-I or SA-I population fires thousands).

:meth:`AfferentCheck.health` is the verdict so far; the phase controller takes it at the
preload's end (docs of :class:`~dexgrip_ros.control.phase.PhaseParams`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dexgrip_ros.core.sensing import CLASS_NAMES, FA_I, SA_I


@dataclass(frozen=True)
class AfferentCheckParams:
    """The check's constants (see the module docstring)."""

    #: spikes of a digit in one tick above the approach's mean that make the contact's
    #: onset: design; the healthy first contact tick fires 19-150 more than the approach
    #: (the sensor's noise makes FA-II fire ~5 a tick), and with 8 the lag measured is
    #: exact on every object and condition above
    onset_spikes: int = 8
    #: the classes that must fire at a contact (type I: every touch excites them)
    check_classes: tuple[int, ...] = (FA_I, SA_I)
    #: the taxels' contact force (N): the preload's contact_n
    contact_n: float = 0.05


@dataclass(frozen=True)
class AfferentHealth:
    """The verdict: the stream's lag behind the taxels (ticks) and the silent classes."""

    #: None before both digits touched
    lag_ticks: int | None = None
    #: True when a digit's onset is not seen yet (lag_ticks is then a lower bound)
    lag_open: bool = False
    silent: tuple[str, ...] = ()

    def faults(self, max_lag_ticks: int) -> list[str]:
        """What is wrong, as short phrases (empty: the stream is healthy)."""
        out = []
        if self.lag_ticks is not None and self.lag_ticks > max_lag_ticks:
            out.append(f"spikes {'>= ' if self.lag_open else ''}{self.lag_ticks} ticks "
                       "behind the taxels")
        if self.silent:
            out.append(f"{', '.join(self.silent)} silent at contact")
        return out


@dataclass
class _DigitState:
    ticks: int = 0
    approach_sum: float = 0.0
    approach_n: int = 0
    contact_tick: int | None = None
    onset_tick: int | None = None
    present: set[int] = field(default_factory=set)
    fired: dict[int, int] = field(default_factory=dict)


class AfferentCheck:
    """Feed every tick's sensing (:meth:`update`); :meth:`health` says what is wrong."""

    def __init__(self, params: AfferentCheckParams | None = None) -> None:
        self.params = params or AfferentCheckParams()
        self._dig = [_DigitState(), _DigitState()]

    def update(self, j: int, contact_force_n: float, unit_class: np.ndarray,
               spike_classes: np.ndarray) -> None:
        """Digit j's tick.

        Its taxels' contact force, its unit table's classes and the classes of its
        tick's spikes (one entry per spike).
        """
        p = self.params
        d = self._dig[j]
        t = d.ticks
        d.ticks += 1
        n = int(np.size(spike_classes))
        if d.contact_tick is None:
            if contact_force_n <= p.contact_n:
                d.approach_sum += n
                d.approach_n += 1
                return
            d.contact_tick = t
            d.present = {int(c) for c in np.unique(unit_class)}
        base = d.approach_sum / d.approach_n if d.approach_n else 0.0
        if d.onset_tick is None and n - base >= p.onset_spikes:
            d.onset_tick = t
        if n:
            codes, counts = np.unique(np.asarray(spike_classes), return_counts=True)
            for c, k in zip(codes.tolist(), counts.tolist(), strict=True):
                d.fired[int(c)] = d.fired.get(int(c), 0) + int(k)

    def health(self) -> AfferentHealth:
        """The verdict so far (lag None until both digits touched)."""
        if any(d.contact_tick is None for d in self._dig):
            return AfferentHealth()
        lags = []
        for d in self._dig:
            if d.onset_tick is not None:
                lags.append((d.onset_tick - d.contact_tick, False))
            else:
                lags.append((d.ticks - d.contact_tick, True))
        lag, open_ = min(lags)
        silent = sorted({CLASS_NAMES[c] for d in self._dig for c in self.params.check_classes
                         if c in d.present and d.fired.get(c, 0) == 0})
        return AfferentHealth(lag, open_, tuple(silent))
