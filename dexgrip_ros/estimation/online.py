"""Both digits' estimators over one scene, fed the hand's streams as they arrive.

The run-time core behind ``estimator_node`` and the in-process closed loop
(``control/closedloop.py``): the node only decodes messages into
:class:`~dexgrip_ros.core.sensing.TaxelBlock` / ``SpikeBlock`` and publishes what
this returns, so the graph and the in-process loop estimate the same way.

Per digit and control tick (the sensing of tick k):

* **slip** (:class:`~dexgrip_ros.estimation.loop.LoopSlipEstimator`, the in-loop
  protocol): the slipping share from the trailing window of spikes and the tick's
  last taxel sample; 0 when no taxel is in contact (the network was trained on
  contact ticks only); ``onset`` when the slip alarm starts
  (:func:`~dexgrip_ros.estimation.loop.alarm_series`'s rule: the share reaches the
  model's threshold after rising by ``RISE`` within ``RISE_TICKS`` ticks).
* **friction**, once per grasp (:class:`~dexgrip_ros.estimation.grasp.GraspFrictionEstimator`,
  the in-grasp protocol): at the tick that ends the preload's friction window,
  timed from the taxels alone by :class:`~dexgrip_ros.control.preload.PreloadWindow`
  (the same contact test the controller's :class:`~dexgrip_ros.control.preload.Preload`
  uses, so both agree on the window without talking). It is emitted before that
  tick's slip output of the same digit.

Why the window is timed from the taxels and not requested by the controller: the
estimate then needs no extra service round trip inside the 10 ms tick, a recorded
bag replayed into a fresh estimator gives the same estimates, and the controller
knows when to expect it (the window's end tick) from its own preload.

Streams may arrive in any order within a tick (taxels come from the simulator, the
spikes of the same samples from the afferent node; they are paired by the block's
start time). A digit's tick is processed once its taxels and spikes and the other
digit's taxels of that tick are in, ticks in order. Ticks that never complete are
dropped after :data:`MAX_PENDING_TICKS` later ones (counted in :attr:`lost`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.control.preload import PreloadParams, PreloadWindow
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.estimates import MU_ESTIMATE_MAX, FrictionEstimate, SlipEstimate
from dexgrip_ros.core.sensing import TaxelBlock, UnitTable
from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation.loop import LoopSlipEstimator

Estimate = SlipEstimate | FrictionEstimate

#: Smallest friction estimate passed on (the networks' linear output is clipped to
#: [MU_FLOOR, MU_ESTIMATE_MAX]).
MU_FLOOR = 0.01
#: Incomplete ticks kept waiting for their other streams before they are given up.
MAX_PENDING_TICKS = 20


@dataclass
class _Tick:
    taxels: dict[str, TaxelBlock] = field(default_factory=dict)
    spikes: dict[str, tuple[UnitTable, Any]] = field(default_factory=dict)
    done: set[str] = field(default_factory=set)


def default_friction_model() -> Path:
    """The committed in-grasp friction model (``models/friction-grasp.pt``)."""
    from dexgrip_ros.estimation.pipeline import model_paths

    return model_paths("friction", "grasp")["trial"]


def _friction_model_path(path: str | Path | None) -> Path | None:
    """The friction model to use, checked now; None if the default is not installed.

    An explicit path must be a valid in-grasp friction model (one-line UserError
    otherwise); the default may be absent (a checkout without it), and then no
    friction estimates are made.
    """
    from dexgrip_ros.estimation.modelfile import read_weights

    if path is None:
        default = default_friction_model()
        if not default.is_file():
            return None
        path = default
    path = Path(path)
    _, meta = read_weights(path)
    feats = meta.get("features") if isinstance(meta.get("features"), dict) else {}
    if meta.get("task") != "friction" or feats.get("protocol") != "grasp":
        raise UserError(f"{path}: a {meta.get('task')}/{feats.get('protocol')} model, not "
                        "friction/grasp (the in-grasp friction protocol)")
    return path


@dataclass(frozen=True)
class _Callable:
    """A friction function in the estimator's place (``estimate(blocks) -> mu``)."""

    fn: Any

    def estimate(self, blocks) -> float:
        return float(self.fn(blocks))


def _stamp_key(t: float) -> int:
    """A block's start time in integer nanoseconds (a message's resolution): the pairing key.

    The afferent model keeps its own clock (t0 + n dt), which can differ from the
    simulator's stamp in the last float bit.
    """
    return int(round(t * 1e9))


def _same_units(a: UnitTable, b: UnitTable) -> bool:
    return a is b or (len(a) == len(b) and np.array_equal(a.unit_class, b.unit_class)
                      and np.array_equal(a.x_m, b.x_m) and np.array_equal(a.y_m, b.y_m))


class OnlineEstimators:
    """Slip every tick and friction once per grasp, for both digits of one scene.

    ``slip_model``: a loop slip model file (None: the committed one).
    ``friction_model``: an in-grasp friction model file (None: the committed one;
    False: no friction estimates; a callable ``(digit, window blocks) -> mu``: that
    instead of the network, e.g. a known-error test double for tuning). ``threshold``:
    the onset threshold (None: the slip model's stored one). Models are loaded, checked
    and kept at construction (a bad file is a one-line UserError here, before any
    message); the estimators
    for a digit are built from its first unit table, and rebuilt only on a reset.
    """

    def __init__(self, slip_model: str | Path | None = None,
                 friction_model: str | Path | None | bool = None,
                 threshold: float | None = None,
                 preload: PreloadParams | None = None) -> None:
        from dexgrip_ros.estimation.loop import check_meta, model_paths
        from dexgrip_ros.estimation.modelfile import read_weights

        # the weights as numpy arrays: the run time never imports torch
        self._slip_file = read_weights(slip_model or model_paths()["trial"])
        check_meta(self._slip_file[1])
        self._friction_path: Path | None = None
        self._friction_fn = friction_model if callable(friction_model) else None
        if friction_model is not False and self._friction_fn is None:
            self._friction_path = _friction_model_path(friction_model)
        self.preload = (preload or PreloadParams()).validate()
        self._threshold = threshold
        if threshold is not None and not 0.0 < float(threshold) < 1.0:
            raise UserError(f"onset threshold must be in (0, 1), got {threshold!r}")
        self.lost = 0
        # the slip estimator's compiled per-tick kernel, loaded now rather than in the
        # first tick (numba's import and its cached machine code: ~0.8 s of CPU)
        from dexgrip_ros.estimation import loopkernel

        loopkernel.warm_up()
        self.reset()

    def set_threshold(self, threshold: float | None) -> None:
        """The slip alarm's threshold from now on (None: the model's own)."""
        if threshold is not None and not 0.0 < float(threshold) < 1.0:
            raise UserError(f"onset threshold must be in (0, 1), got {threshold!r}")
        self._threshold = threshold
        for est in self._slip.values():
            est.threshold = self._model_threshold if threshold is None else float(threshold)

    @property
    def friction_enabled(self) -> bool:
        return self._friction_path is not None or self._friction_fn is not None

    def reset(self) -> None:
        """Forget the scene: estimators, windows, pending ticks (``sim/scene_reset``)."""
        self._slip: dict[str, LoopSlipEstimator] = {}
        self._friction: dict[str, Any] = {}
        self._units: dict[str, UnitTable] = {}
        self._window = PreloadWindow(self.preload)
        self._blocks: dict[str, deque] = {d: deque(maxlen=self.preload.window_ticks)
                                          for d in DIGITS}
        self._ticks: dict[int, _Tick] = {}
        self._by_stamp: dict[str, dict[int, int]] = {d: {} for d in DIGITS}
        self._early: dict[str, dict[int, tuple[UnitTable, Any]]] = {d: {} for d in DIGITS}
        self._next: dict[str, int] = dict.fromkeys(DIGITS, -1)   # last processed tick
        self._observed = -1                                      # last tick seen by the window
        self._friction_due: int | None = None

    # -- input ---------------------------------------------------------------------
    def add_taxels(self, block: TaxelBlock) -> list[Estimate]:
        """A digit's taxel block of one tick; the outputs it completes."""
        d = block.digit
        if block.tick <= self._next[d]:
            raise UserError(f"{d}: taxels of tick {block.tick} after tick {self._next[d]}")
        self._ticks.setdefault(block.tick, _Tick()).taxels[d] = block
        key = _stamp_key(block.stamp)
        stamps = self._by_stamp[d]
        stamps[key] = block.tick
        if len(stamps) > MAX_PENDING_TICKS:   # spikes that never came: forget the oldest
            stamps.pop(next(iter(stamps)))
        early = self._early[d].pop(key, None)
        if early is not None:
            self._ticks[block.tick].spikes[d] = early
        return self._advance()

    def add_spikes(self, digit: str, units: UnitTable, block) -> list[Estimate]:
        """A digit's spike block (the afferent model's output for one taxel block)."""
        if digit not in DIGITS:
            raise UserError(f"unknown digit {digit!r}")
        known = self._units.get(digit)
        if known is not None and not _same_units(known, units):
            raise UserError(f"{digit}: the unit table changed mid-scene ({len(units)} units, "
                            f"was {len(known)})")
        key = _stamp_key(block.t0)
        tick = self._by_stamp[digit].pop(key, None)
        if tick is None:
            if len(self._early[digit]) >= MAX_PENDING_TICKS:
                self._early[digit].pop(next(iter(self._early[digit])))
                self.lost += 1
            self._early[digit][key] = (units, block)
            return []
        t = self._ticks.get(tick)
        if t is None or digit not in t.taxels or digit in t.done:
            # its tick was given up already (dropped as stale, or the digit's spikes were
            # taken for lost): too late to estimate, and its taxels are gone
            self.lost += 1
            return []
        t.spikes[digit] = (units, block)
        return self._advance()

    # -- processing ------------------------------------------------------------------
    def _estimators(self, digit: str, units: UnitTable, dt: float) -> LoopSlipEstimator:
        est = self._slip.get(digit)
        if est is None:
            model, meta = self._slip_file
            est = LoopSlipEstimator(model, meta, units, dt)   # UserError: units don't fit
            self._model_threshold = est.threshold
            if self._threshold is not None:
                est.threshold = float(self._threshold)
            if self._friction_fn is not None:
                fn = self._friction_fn
                self._friction[digit] = _Callable(lambda blocks, d=digit: fn(d, blocks))
            elif self._friction_path is not None:
                from dexgrip_ros.estimation.grasp import GraspFrictionEstimator

                self._friction[digit] = GraspFrictionEstimator.from_file(
                    self._friction_path, units, dt)
            self._slip[digit] = est
            self._units[digit] = units
        return est

    def _advance(self) -> list[Estimate]:
        """Process every digit-tick that is complete, each digit's ticks in order.

        A reliable stream delivers in order: once a later tick holds a stream's message,
        that stream's message of an earlier tick will never come, and the earlier tick
        is given up for it at once (counted in :attr:`lost`) instead of holding every
        later tick back.
        """
        out: list[Estimate] = []
        blocked: set[str] = set()
        ticks = sorted(self._ticks)
        for i, tick in enumerate(ticks):
            t = self._ticks[tick]
            later = [self._ticks[j] for j in ticks[i + 1:]]
            if tick > self._observed:
                missing = [d for d in DIGITS if d not in t.taxels]
                if not missing:
                    if self._window.observe(tick, t.taxels):
                        self._friction_due = tick
                elif all(any(d in u.taxels for u in later) for d in missing):
                    self.lost += 1            # the window skips a tick whose taxels were lost
                else:
                    break                     # the window sees the ticks in order
                self._observed = tick
            for d in DIGITS:
                if d in t.done or d in blocked:
                    continue
                if d not in t.spikes:
                    if any(d in u.spikes for u in later):
                        t.done.add(d)         # lost on its way: no estimate of this tick
                        self.lost += 1
                        continue
                    blocked.add(d)            # this digit's later ticks wait for this one
                    continue
                out.extend(self._process(d, tick, t))
                t.done.add(d)
                self._next[d] = tick
            if len(t.done) == len(DIGITS):
                del self._ticks[tick]
        self._drop_stale()
        return out

    def _process(self, d: str, tick: int, t: _Tick) -> list[Estimate]:
        units, block = t.spikes[d]
        taxels = t.taxels[d]
        est = self._estimators(d, units, block.dt)
        share = est.update(block, taxels)
        last = taxels.normal_n[-1]
        contact = int(np.count_nonzero(last > est.params["contact_n"]))
        if contact == 0:
            share = 0.0
        # the slip alarm's onset rule is the estimator's own (loop.alarm_series: the
        # threshold reached after a rise, so a plateau near it does not dither)
        onset = est.onset and contact > 0
        stamp = taxels.stamp + (taxels.samples - 1) * taxels.sample_period_s
        out: list[Estimate] = []
        self._blocks[d].append((tick, block))
        if self._friction_due == tick and d in self._friction:
            window = self._window.window
            blocks = list(self._blocks[d])
            if window is not None and [k for k, _ in blocks] == list(range(window[0],
                                                                           window[1] + 1)):
                mu = self._friction[d].estimate([b for _, b in blocks])
                # a linear output can leave the physical range on an odd grasp
                mu = min(max(mu, MU_FLOOR), MU_ESTIMATE_MAX)
                out.append(FrictionEstimate(d, tick, stamp, mu))
            else:
                self.lost += 1   # a tick of the window never came: no estimate this grasp
        out.append(SlipEstimate(d, tick, stamp, float(share), contact, bool(onset)))
        return out

    def _drop_stale(self) -> None:
        if len(self._ticks) <= MAX_PENDING_TICKS:
            return
        for tick in sorted(self._ticks)[:len(self._ticks) - MAX_PENDING_TICKS]:
            t = self._ticks.pop(tick)
            self.lost += len(DIGITS) - len(t.done)
            for d in DIGITS:
                self._next[d] = max(self._next[d], tick)
            self._observed = max(self._observed, tick)
