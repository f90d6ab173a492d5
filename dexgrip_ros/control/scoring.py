"""Scoring a lift after the fact: the per-tick :class:`LiftTrace` and :func:`score`.

A trace holds, per control tick, what the controller did (phase, command, the slip
estimate it saw) *and* the simulator's ground truth (object height, table contact,
true slipping share, true contact forces, true mu per face). The truth is for
scoring only: no controller ever receives a trace. Two producers fill one:

- the in-process loop (:func:`dexgrip_ros.control.closedloop.run_lift`), straight
  from the world's step results;
- the ROS graph (controller_node / ``dexgrip lift``), from the messages of each
  tick: GraspState / GripCommand (phase and command), SlipEstimate (estimate),
  ``sim/ground_truth/*`` (truth). Use :class:`TraceBuilder`: one
  :meth:`TraceBuilder.add` per tick, then :meth:`TraceBuilder.build`.

:func:`score` turns a trace into the JSON that ``dexgrip lift --json`` prints at the
top level (keys in :data:`SCORE_KEYS`).

Definitions (all from truth unless said):

- *lifted*: the object was off the table for at least ``LIFT_OFF_TICKS`` ticks in a
  row and rose at least ``LIFT_MIN_M`` above its start.
- *dropped*: after lift-off, a tick with the object off the table and a digit out of
  contact (true normal force below ``CONTACT_N``), or the object back on the table
  before the controller's replacement began (it slid out).
- *released*: lifted, not dropped, and at the last tick the object rests on the table
  and neither digit touches it.
- *slip events*: per digit, rising crossings of the true slipping share through
  ``SLIP_SHARE`` after ``QUIET_TICKS`` below it (the estimators' onset definition,
  ``estimation/loop.py``), from the end of the preload to the start of the release.
- *hold safety margin*: median over the hold ticks of GF / GF_min - 1, where GF_min
  is the smallest grip that holds the load with the true mu of each face and the
  surface angle: a face of friction mu at surface angle alpha carries
  ``g(mu) = (mu cos a - sin a) / (cos a + mu sin a)`` of load per newton of grip
  (thesis §4.4; ``g = mu`` for parallel faces), so GF_min = L / (g(mu_t) + g(mu_f)),
  L/(mu1 + mu2) for parallel faces. L is the object's weight (the hold is static
  apart from the translation's small accelerations). With the centre of mass off the
  grip axis by a lever d across the faces, the contacts also carry the torque
  M = m g d about the grip axis, and GF_min is the larger of that and the grip whose
  two full-slip torsional moments hold M (thesis eq. 4.2, Lubkin's 0.59 mu P a, a the
  pad's Hertz contact radius: P = (M / (0.59 (mu1 + mu2) alpha^(1/3)))^(3/4),
  :mod:`dexgrip_ros.control.torsion`); the simulated contact's linear and torsional
  limits are independent, so the larger one is the grip that holds.
- *time to lift-off*: from the lift's start (tick 0) to the first tick of the
  sustained lift-off (truth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dexgrip_ros.control.torsion import LUBKIN, PAD_ALPHA_M3_PER_N
from dexgrip_ros.core.constants import DIGITS, GRAVITY_MPS2
from dexgrip_ros.errors import UserError

#: Keys of :func:`score`'s result that ``dexgrip lift --json`` prints at the top level.
SCORE_KEYS = ("lifted", "dropped", "released", "slip_events", "max_slip_fraction",
              "hold_safety_margin", "peak_grip_force_n", "mu_true", "mu_estimate",
              "time_to_liftoff_s", "phases")
#: Ticks off the table in a row that make a lift-off (20 ms at 10 ms ticks, as
#: control/events.py's 20 ms).
LIFT_OFF_TICKS = 2
#: Height the object must rise above its start to count as lifted (m).
LIFT_MIN_M = 0.002
#: True normal force (N) below which a digit does not touch the object: the preload's
#: contact threshold (control/preload.py, 10x the taxel noise of a pad's sum).
CONTACT_N = 0.05
#: Slipping share that makes a slip, and quiet ticks before an onset: the in-loop slip
#: protocol's onset definition (estimation/loop.py THRESHOLD, QUIET_TICKS).
SLIP_SHARE = 0.1
QUIET_TICKS = 10
#: Phases that count as the hold for the safety margin.
HOLD_PHASES = ("hold",)
#: Phases from which slips no longer count (the hand lets go on purpose).
RELEASE_PHASES = ("unloading", "release", "done")
#: Phases before which slips do not count (closing on the object, pressing).
PRELOAD_PHASES = ("init", "approach", "preload")
#: Phases that come after the hold: a table contact before them is a drop.
REPLACE_PHASES = ("replace", "unloading", "release", "done")
#: Rotation of the object in the hold, from its resting orientation at the lift's
#: first tick (deg), past which the hold is scored ``tilted``. A box between two round,
#: force-controlled pads can roll in the grasp (docs/CONTROL.md, "The in-grasp roll")
#: and be carried wedged on an edge, up to 90 deg turned, without touching the table:
#: not a hold anyone would call one. 15 deg: about twice the largest roll the phase
#: controller leaves in the standard suite (the mu 0.2, 1 kg block at the grip limit,
#: 7-9 deg).
TILT_MAX_DEG = 15.0


def load_per_grip(mu: float, alpha_rad: float) -> float:
    """Load a face of friction ``mu`` at surface angle ``alpha`` carries per N of grip.

    Thesis §4.4 (NF = HF cos a - VF sin a, TF = HF sin a + VF cos a, slip at TF = mu NF)
    solved for VF/HF; 0 when the face cannot carry load at all (mu <= tan a).
    """
    c, s = math.cos(alpha_rad), math.sin(alpha_rad)
    return max(0.0, (mu * c - s) / (c + mu * s))


def min_grip_force(load_n: float, mu: tuple[float, float], alpha_rad: float = 0.0,
                   torque_nm: float = 0.0) -> float:
    """GF_min (N): the smallest common grip that holds ``load_n`` with faces ``mu``.

    Parallel faces: L / (mu1 + mu2). inf when neither face can carry load. With a
    ``torque_nm`` about the grip axis, at least the grip whose two contacts' full-slip
    torsional moments sum to it (:func:`min_grip_force_torsion`).
    """
    g = load_per_grip(mu[0], alpha_rad) + load_per_grip(mu[1], alpha_rad)
    linear = load_n / g if g > 0 else math.inf
    return max(linear, min_grip_force_torsion(torque_nm, mu))


def min_grip_force_torsion(torque_nm: float, mu: tuple[float, float]) -> float:
    """The grip whose two contacts' full-slip moments (thesis eq. 4.2) sum to ``torque_nm``."""
    if not torque_nm > 0.0:
        return 0.0
    return (torque_nm / (LUBKIN * (mu[0] + mu[1]) * PAD_ALPHA_M3_PER_N ** (1.0 / 3.0))) ** 0.75


@dataclass
class LiftTrace:
    """One lift, per control tick (length T arrays; per-digit arrays (T, 2) in DIGITS order).

    What the controller did and saw:
      ``t`` sim time at the tick's end (s); ``phase`` the controller's phase after
      the tick (str); ``grip_force_n`` the grip commanded *for* the tick (the command
      the tick ran); ``load_force_n`` (T, 2) per digit; ``arm_velocity_mps`` (T, 3);
      ``slip_share`` / ``slip_onset`` (T, 2) the slip estimate of the tick.
    Truth (scoring only, never given to a controller):
      ``object_z_m`` object centre height; ``table_contact`` bool;
      ``true_slip_share`` (T, 2) slipping share of contact taxels at the tick's end;
      ``contact_normal_n`` (T, 2) and ``contact_tangential_n`` (T, 2, 2: x, y in the
      taxel frame) true contact forces at the tick's end; ``object_tilt_rad`` (T,)
      the object's rotation from its orientation at the first tick (NaN: not known).
    Per lift: ``mu_true`` per face (static), ``mass_kg``, ``surface_angle_rad`` (true),
    ``mu_estimate`` the friction estimate the controller received per digit (nan: none),
    ``tick_s``, ``target_height_m``, ``events`` (tick, name) the controller reported,
    ``report`` the controller's LiftReport as a dict (optional).

    Build one with :class:`TraceBuilder` (tick by tick) or directly from arrays; the
    constructor checks the shapes (:meth:`validate`).
    """

    t: np.ndarray
    phase: np.ndarray
    grip_force_n: np.ndarray
    load_force_n: np.ndarray
    arm_velocity_mps: np.ndarray
    slip_share: np.ndarray
    slip_onset: np.ndarray
    object_z_m: np.ndarray
    table_contact: np.ndarray
    true_slip_share: np.ndarray
    contact_normal_n: np.ndarray
    contact_tangential_n: np.ndarray
    mu_true: tuple[float, float]
    mass_kg: float
    surface_angle_rad: float = 0.0
    mu_estimate: tuple[float, float] = (math.nan, math.nan)
    tick_s: float = 0.010
    target_height_m: float = math.nan
    events: list[tuple[int, str]] = field(default_factory=list)
    report: dict[str, Any] | None = None
    object_tilt_rad: np.ndarray | None = None
    #: the centre of mass's horizontal distance from the grip axis, across the faces
    #: (m; truth): the lever of the torque load m g d about the grip axis
    com_lever_m: float = 0.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> LiftTrace:
        n = int(np.shape(self.t)[0]) if np.ndim(self.t) == 1 else -1
        if n < 0:
            raise UserError(f"lift trace: t must be 1-D, got shape {np.shape(self.t)}")
        want = {"phase": (n,), "grip_force_n": (n,), "load_force_n": (n, 2),
                "arm_velocity_mps": (n, 3), "slip_share": (n, 2), "slip_onset": (n, 2),
                "object_z_m": (n,), "table_contact": (n,), "true_slip_share": (n, 2),
                "contact_normal_n": (n, 2), "contact_tangential_n": (n, 2, 2)}
        kinds = {"phase": str, "slip_onset": bool, "table_contact": bool}
        self.t = np.asarray(self.t, np.float64)
        for name, shape in want.items():
            kind = kinds.get(name, np.float64)
            a = np.asarray(getattr(self, name), dtype=kind)
            if a.shape != shape:
                raise UserError(f"lift trace: {name} has shape {a.shape}, expected {shape}")
            setattr(self, name, a)
        tilt = np.full(n, np.nan) if self.object_tilt_rad is None else \
            np.asarray(self.object_tilt_rad, np.float64)
        if tilt.shape != (n,):
            raise UserError(f"lift trace: object_tilt_rad has shape {tilt.shape}, "
                            f"expected {(n,)}")
        self.object_tilt_rad = tilt
        self.mu_true = tuple(float(m) for m in self.mu_true)
        self.mu_estimate = tuple(float(m) for m in self.mu_estimate)
        if len(self.mu_true) != 2 or min(self.mu_true) <= 0:
            raise UserError(f"lift trace: mu_true must be 2 positive numbers, got {self.mu_true}")
        if not self.mass_kg > 0:
            raise UserError(f"lift trace: mass_kg must be > 0, got {self.mass_kg}")
        return self

    def __len__(self) -> int:
        return int(self.t.size)

    def phase_spans(self) -> list[dict[str, Any]]:
        """The phases in order: name, first and last tick's end time (s)."""
        out: list[dict[str, Any]] = []
        for i, p in enumerate(self.phase):
            if out and out[-1]["name"] == p:
                out[-1]["t_end"] = float(self.t[i])
            else:
                t0 = float(self.t[i - 1]) if i else float(self.t[0]) - self.tick_s
                out.append({"name": str(p), "t_start": t0, "t_end": float(self.t[i])})
        return out


class TraceBuilder:
    """Fill a :class:`LiftTrace` tick by tick (e.g. from the ROS messages of each tick).

    ``TraceBuilder(mu_true=(mt, mf), mass_kg=m, surface_angle_rad=a)``, then per tick
    :meth:`add` with that tick's values, then :meth:`build`.
    """

    def __init__(self, mu_true: tuple[float, float], mass_kg: float,
                 surface_angle_rad: float = 0.0, tick_s: float = 0.010,
                 target_height_m: float = math.nan, com_lever_m: float = 0.0) -> None:
        self.meta = {"mu_true": tuple(mu_true), "mass_kg": float(mass_kg),
                     "surface_angle_rad": float(surface_angle_rad), "tick_s": float(tick_s),
                     "target_height_m": float(target_height_m),
                     "com_lever_m": float(com_lever_m)}
        self.rows: dict[str, list] = {k: [] for k in (
            "t", "phase", "grip_force_n", "load_force_n", "arm_velocity_mps", "slip_share",
            "slip_onset", "object_z_m", "table_contact", "true_slip_share",
            "contact_normal_n", "contact_tangential_n", "object_tilt_rad")}
        self.q0: np.ndarray | None = None
        self.events: list[tuple[int, str]] = []
        self.mu_estimate = (math.nan, math.nan)

    def add(self, *, t: float, phase: str, grip_force_n: float,
            load_force_n: tuple[float, float], arm_velocity_mps: tuple[float, float, float],
            slip_share: tuple[float, float], slip_onset: tuple[bool, bool],
            object_z_m: float, table_contact: bool, true_slip_share: tuple[float, float],
            contact_normal_n: tuple[float, float],
            contact_tangential_n: tuple[tuple[float, float], tuple[float, float]],
            events: list[str] | None = None,
            object_orientation: Any = None) -> None:
        """One tick: the command it ran, the phase after it, its estimate and truth.

        ``object_orientation``: the object's quaternion (x, y, z, w) at the tick's end;
        the tilt is its rotation from the first tick's (NaN without one).
        """
        r = self.rows
        tilt = math.nan
        if object_orientation is not None:
            q = np.asarray(object_orientation, np.float64).reshape(4)
            if self.q0 is None:
                self.q0 = q
            tilt = rotation_angle_rad(self.q0, q)
        r["object_tilt_rad"].append(tilt)
        r["t"].append(t)
        r["phase"].append(phase)
        r["grip_force_n"].append(grip_force_n)
        r["load_force_n"].append(tuple(load_force_n))
        r["arm_velocity_mps"].append(tuple(arm_velocity_mps))
        r["slip_share"].append(tuple(slip_share))
        r["slip_onset"].append(tuple(slip_onset))
        r["object_z_m"].append(object_z_m)
        r["table_contact"].append(bool(table_contact))
        r["true_slip_share"].append(tuple(true_slip_share))
        r["contact_normal_n"].append(tuple(contact_normal_n))
        r["contact_tangential_n"].append(np.asarray(contact_tangential_n, float).reshape(2, 2))
        tick = len(r["t"]) - 1
        self.events.extend((tick, e) for e in (events or []))

    def build(self, report: dict[str, Any] | None = None) -> LiftTrace:
        r = self.rows
        n = len(r["t"])

        def arr(name: str, shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
            return np.asarray(r[name], dtype).reshape((n, *shape)) if n else \
                np.zeros((0, *shape), dtype)

        return LiftTrace(
            t=arr("t", ()), phase=np.asarray(r["phase"], str).reshape(n),
            grip_force_n=arr("grip_force_n", ()), load_force_n=arr("load_force_n", (2,)),
            arm_velocity_mps=arr("arm_velocity_mps", (3,)), slip_share=arr("slip_share", (2,)),
            slip_onset=arr("slip_onset", (2,), bool), object_z_m=arr("object_z_m", ()),
            table_contact=arr("table_contact", (), bool),
            true_slip_share=arr("true_slip_share", (2,)),
            contact_normal_n=arr("contact_normal_n", (2,)),
            contact_tangential_n=arr("contact_tangential_n", (2, 2)),
            object_tilt_rad=arr("object_tilt_rad", ()), mu_estimate=self.mu_estimate,
            events=list(self.events), report=report,
            **self.meta)


def rotation_angle_rad(q0: Any, q1: Any) -> float:
    """Angle (rad, 0..pi) of the rotation from unit quaternion ``q0`` to ``q1`` (x, y, z, w).

    NaN if either is not a finite, non-zero quaternion.
    """
    a, b = np.asarray(q0, np.float64), np.asarray(q1, np.float64)
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if not (math.isfinite(na) and math.isfinite(nb) and na > 0 and nb > 0):
        return math.nan
    c = abs(float(a @ b)) / (na * nb)
    return 2.0 * math.acos(min(1.0, c))


def _liftoff_tick(tr: LiftTrace) -> int | None:
    off = ~tr.table_contact
    z0 = float(tr.object_z_m[0]) if len(tr) else 0.0
    run = 0
    for i in range(len(tr)):
        run = run + 1 if off[i] else 0
        if run >= LIFT_OFF_TICKS:
            first = i - run + 1
            rest = tr.object_z_m[first:]
            if rest.size and float(rest.max()) - z0 >= LIFT_MIN_M:
                return first
    return None


def _rising_onsets(share: np.ndarray, mask: np.ndarray) -> int:
    """Onsets of ``share`` >= SLIP_SHARE after QUIET_TICKS below it, inside ``mask``."""
    above = share >= SLIP_SHARE
    n = 0
    quiet = QUIET_TICKS      # the first tick in the mask may start an onset
    for i in range(share.size):
        if not mask[i]:
            quiet = QUIET_TICKS if not above[i] else 0
            continue
        if above[i]:
            if quiet >= QUIET_TICKS:
                n += 1
            quiet = 0
        else:
            quiet += 1
    return n


def _nan_to_none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def score(trace: LiftTrace, spec: Any = None) -> dict[str, Any]:
    """The lift's score from its trace (truth): the JSON of ``dexgrip lift --json``.

    ``spec`` (an ObjectSpec, optional) only adds its description under ``object``;
    everything scored comes from the trace. Floats that cannot be measured (no hold,
    no lift-off) are None.
    """
    tr = trace
    T = len(tr)
    phase = tr.phase
    lo = _liftoff_tick(tr)
    lifted = lo is not None
    dropped = False
    drop_tick = None
    if lifted:
        replace = np.isin(phase, REPLACE_PHASES)
        first_replace = int(np.argmax(replace)) if replace.any() else T
        # off the table (and above its resting height: Bullet's contact may flicker at
        # rest) with a digit out of contact, at any phase after lift-off
        up = tr.object_z_m - tr.object_z_m[0] > LIFT_MIN_M
        lost = (tr.contact_normal_n < CONTACT_N).any(axis=1) & ~tr.table_contact & up
        lost[:lo] = False
        back = tr.table_contact.copy()
        back[:lo] = False
        back[first_replace:] = False
        bad = np.flatnonzero(lost | back)
        if bad.size:
            dropped, drop_tick = True, int(bad[0])
    released = bool(lifted and not dropped and T and tr.table_contact[-1]
                    and (tr.contact_normal_n[-1] < CONTACT_N).all())
    grasp = ~np.isin(phase, PRELOAD_PHASES + RELEASE_PHASES)
    slip_events = sum(_rising_onsets(tr.true_slip_share[:, j], grasp) for j in range(2))
    max_slip = float(tr.true_slip_share[grasp].max()) if grasp.any() else 0.0
    hold = np.isin(phase, HOLD_PHASES) & ~tr.table_contact
    weight = tr.mass_kg * GRAVITY_MPS2
    gf_min = min_grip_force(weight, tr.mu_true, tr.surface_angle_rad,
                            weight * tr.com_lever_m)
    margin = float(np.median(tr.grip_force_n[hold] / gf_min - 1.0)) \
        if hold.any() and math.isfinite(gf_min) else math.nan
    t_start = float(tr.t[0]) - tr.tick_s if T else 0.0
    tilts = tr.object_tilt_rad[hold]
    tilt = float(np.degrees(tilts.max())) if tilts.size and np.isfinite(tilts).all() \
        else math.nan
    out: dict[str, Any] = {
        "lifted": bool(lifted), "dropped": bool(dropped), "released": released,
        "slip_events": int(slip_events), "max_slip_fraction": max_slip,
        "hold_safety_margin": _nan_to_none(margin),
        "peak_grip_force_n": float(tr.grip_force_n.max()) if T else 0.0,
        "mu_true": dict(zip(DIGITS, tr.mu_true, strict=True)),
        "mu_estimate": {d: _nan_to_none(m) for d, m in zip(DIGITS, tr.mu_estimate,
                                                             strict=True)},
        "time_to_liftoff_s": _nan_to_none(float(tr.t[lo]) - t_start if lifted else math.nan),
        "phases": tr.phase_spans(),
        "gf_min_n": _nan_to_none(gf_min),
        "hold_ticks": int(hold.sum()),
        "max_lift_m": float(tr.object_z_m.max() - tr.object_z_m[0]) if T else 0.0,
        "drop_t_s": _nan_to_none(float(tr.t[drop_tick]) if drop_tick is not None else math.nan),
        "duration_s": float(tr.t[-1] - t_start) if T else 0.0,
        "hold_max_tilt_deg": _nan_to_none(tilt),
        "tilted": bool(tilt > TILT_MAX_DEG),
    }
    if tr.report is not None:
        out["controller"] = {k: tr.report.get(k) for k in ("outcome", "reason", "slip_events",
                                                           "time_to_liftoff_s",
                                                           "estimated_weight_n")}
    if spec is not None and hasattr(spec, "to_dict"):
        out["object"] = spec.to_dict()
    return out
