"""The open-loop scripted lift: grip, load, lift-off, hold, replace, release.

The force and arm profile is a fixed function of time (scaled to the object's
weight and friction, which the script is told), reused by the simulator
benchmark and by the afferent experiments.  The *events* in the record are
detected from the simulated state, not copied from the schedule: contact is the
first taxel contact, lift-off the moment the object leaves the table (for at least
20 ms), a slip the
interval in which at least 75 % of the contact taxels of both digits slide,
table contact the moment the object touches the table again, release ends when
the last taxel loses contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dexgrip_ros.errors import UserError
from dexgrip_ros.sim.objects import ObjectSpec
from dexgrip_ros.sim.skin import SkinConfig
from dexgrip_ros.sim.world import DIGITS, MAX_FORCE_N, GripCommand, GripperWorld

# schedule (s)
T_LOAD = 0.20           # preload (closing on the object) until here
T_LOAD_END = 0.60       # load ramp end
T_TRANS = 0.65          # arm starts rising
T_HOLD = 0.95           # arm stops: static hold
T_SLIP = 1.15           # optional grip-force drop (slip perturbation)
T_SLIP_LEN = 0.04
T_REPLACE = 1.55        # arm goes down,
T_LOWERED = 1.93        # until here: 6 mm past the table, within the digits' travel
T_RELEASE = 2.10        # load, then grip, ramp down
T_END = 2.50
PRELOAD_N = 0.8
SAFETY = 1.6            # grip force = preload + SAFETY * load / mu from loading to release
LOAD_PEAK = 0.6         # peak load per digit as a share of the weight
ARM_SPEED = 0.1         # m/s
SLIP_GRIP_SHARE = 0.7   # grip during the perturbation, share of the slip limit


ARM_RAMP_S = 0.06       # arm speed ramps (raised cosine) at each start and stop
SETTLE_S = 0.10         # load eases from its peak to the holding load after T_LOAD_END
UNLOAD_S = 0.10         # load ramp down at release, then
UNGRIP_S = 0.15         # grip ramp down


def _smooth_window(t: float, t0: float, t1: float) -> float:
    """1 inside [t0, t1], 0 outside, with raised-cosine ramps of ARM_RAMP_S."""
    if t <= t0 or t >= t1:
        return 0.0
    r = min(t - t0, t1 - t) / ARM_RAMP_S
    return 1.0 if r >= 1.0 else 0.5 - 0.5 * math.cos(math.pi * r)


def _ease(t: float, t0: float, t1: float) -> float:
    """0 before t0, 1 after t1, the minimum-jerk polynomial 10x^3 - 15x^4 + 6x^5 between.

    Its rate is bell-shaped, as in human grip-load force rates (Johansson & Westling
    1988), and it starts and ends with zero rate and acceleration: the script itself puts
    no kinks into the forces, so a transient in the FA-II band comes from the mechanics
    (touch, lift-off, table contact), not from the schedule.
    """
    if t <= t0:
        return 0.0
    if t >= t1:
        return 1.0
    x = (t - t0) / (t1 - t0)
    return x * x * x * (10.0 + x * (6.0 * x - 15.0))


def _profile_params(spec: ObjectSpec) -> tuple[float, float, float]:
    mats = spec.face_materials.values()
    return (spec.weight_n, min(m.mu_static for m in mats), min(m.mu_dynamic for m in mats))


def check_grip_feasible(spec: ObjectSpec) -> float:
    """The script's peak grip force for ``spec`` (N); UserError if the actuators can't.

    The grip peaks with the load: preload + SAFETY x LOAD_PEAK x weight / mu.
    """
    W, mu, _ = _profile_params(spec)
    peak = PRELOAD_N + SAFETY * LOAD_PEAK * W / mu
    if peak > MAX_FORCE_N:
        raise UserError(f"scripted lift: {spec.name} needs {peak:.1f} N of grip, above the "
                        f"{MAX_FORCE_N:g} N actuator limit")
    return peak


def lift_command(t: float, spec: ObjectSpec, slip_perturbation: bool = False,
                 params: tuple[float, float, float] | None = None) -> GripCommand:
    """The scripted command at time ``t`` for ``spec``.

    ``params``: cached (weight, mu_static, mu_dynamic) of the spec, computed when omitted.
    Every force and the arm speed are smooth in time (continuous rate), apart from the
    optional slip perturbation, which is a deliberate grip-force drop.
    """
    W, mu, mu_d = params or _profile_params(spec)
    hold_lf = 0.5 * W
    peak_lf = LOAD_PEAK * W
    lf = (peak_lf * _ease(t, T_LOAD, T_LOAD_END)
          - (peak_lf - hold_lf) * _ease(t, T_LOAD_END, T_LOAD_END + SETTLE_S)) \
        * (1.0 - _ease(t, T_RELEASE, T_RELEASE + UNLOAD_S))
    # grip and load rise and fall in parallel (thesis l. 159-170): preload plus
    # SAFETY x load / mu, so the grip has no knee where the load takes over; then open
    gf = PRELOAD_N + SAFETY * lf / mu if t < T_RELEASE + UNLOAD_S else \
        PRELOAD_N * (1.0 - _ease(t, T_RELEASE + UNLOAD_S, T_RELEASE + UNLOAD_S + UNGRIP_S))
    if slip_perturbation and T_SLIP <= t < T_SLIP + T_SLIP_LEN:
        gf = SLIP_GRIP_SHARE * hold_lf / mu_d
    vz = ARM_SPEED * (_smooth_window(t, T_TRANS, T_HOLD)
                      - _smooth_window(t, T_REPLACE, T_LOWERED))
    return GripCommand(grip_force_n=gf, load_force_thumb_n=lf, load_force_finger_n=lf,
                       arm_velocity_mps=(0.0, 0.0, vz))


@dataclass
class LiftRecord:
    """Time series of one scripted lift.

    Per-digit arrays are dicts keyed by 'thumb' / 'finger' with shape (T, rows, cols)
    (taxel forces as float32, as in the node's messages);
    ``events`` is a list of (name, t_start, t_end) detected from the simulated state.
    """

    t: np.ndarray
    normal_n: dict[str, np.ndarray]
    shear_x_n: dict[str, np.ndarray]
    shear_y_n: dict[str, np.ndarray]
    contact: dict[str, np.ndarray]
    slipping: dict[str, np.ndarray]
    object_z: np.ndarray
    grip_force_n: np.ndarray            # commanded
    load_force_n: np.ndarray            # commanded, both digits together
    contact_normal_n: dict[str, np.ndarray]
    contact_tangential_n: dict[str, np.ndarray]   # (T, 2) in the taxel frame
    slip_fraction: dict[str, np.ndarray]
    table_contact: np.ndarray
    events: list[tuple[str, float, float]] = field(default_factory=list)
    dt: float = 1e-3
    spec: ObjectSpec | None = None
    skin: SkinConfig | None = None
    wall_time_s: float = 0.0
    time_physics_s: float = 0.0
    time_skin_s: float = 0.0

    def event(self, name: str) -> tuple[float, float] | None:
        for n, a, b in self.events:
            if n == name:
                return (a, b)
        return None

    def summary(self) -> dict[str, Any]:
        return {"duration_s": float(self.t[-1]) if self.t.size else 0.0, "dt": self.dt,
                "max_object_lift_m": float(self.object_z.max() - self.object_z[0]),
                "events": [{"name": n, "t_start": a, "t_end": b} for n, a, b in self.events],
                "object": self.spec.to_dict() if self.spec else None}


def _first(mask: np.ndarray, t: np.ndarray, after: float = -1.0) -> float | None:
    idx = np.flatnonzero(mask & (t >= after))
    return float(t[idx[0]]) if idx.size else None


def _detect_events(rec: LiftRecord, slip_perturbation: bool) -> list[tuple[str, float, float]]:
    t = rec.t
    any_contact = rec.contact["thumb"].any(axis=(1, 2)) | rec.contact["finger"].any(axis=(1, 2))
    ev: list[tuple[str, float, float]] = []
    t_contact = _first(any_contact, t)
    if t_contact is not None:
        ev.append(("contact", t_contact, max(t_contact, T_LOAD)))
    # lift-off: the object leaves the table and stays off for 20 ms
    off = ~rec.table_contact
    k = max(1, int(round(0.02 / rec.dt)))
    stays_off = np.array([off[i:i + k].all() for i in range(off.size)]) if off.any() else off
    t_lift = _first(stays_off, t, after=T_LOAD)
    ev.append(("loading", T_LOAD, t_lift if t_lift is not None else T_LOAD_END))
    if t_lift is None:
        return ev
    ev.append(("liftoff", t_lift, max(t_lift, T_HOLD)))
    ev.append(("hold", T_HOLD, T_REPLACE))
    if slip_perturbation:
        sf = np.minimum(rec.slip_fraction["thumb"], rec.slip_fraction["finger"])
        win = (t >= T_SLIP) & (t < T_SLIP + T_SLIP_LEN + 0.1)
        idx = np.flatnonzero(win & (sf >= 0.75))
        if idx.size:
            ev.append(("slip", float(t[idx[0]]), float(t[idx[-1]])))
    t_table = _first(rec.table_contact, t, after=T_REPLACE)
    if t_table is not None:
        ev.append(("table_contact", t_table, max(t_table, T_RELEASE)))
    lost = _first(~any_contact, t, after=T_RELEASE)
    ev.append(("release", T_RELEASE, lost if lost is not None else float(t[-1])))
    ev.sort(key=lambda e: e[1])
    return ev


def scripted_lift(spec: ObjectSpec | None = None, skin: SkinConfig | None = None,
                  dt: float = 1e-3, slip_perturbation: bool = False, seed: int = 0,
                  world: GripperWorld | None = None, duration_s: float = T_END) -> LiftRecord:
    """Run the scripted lift of ``spec`` (default: 0.2 kg plastic box) and record it."""
    import time

    spec = (spec or ObjectSpec()).validate()
    check_grip_feasible(spec)       # before the world steps, not when the command fails
    own = world is None
    if own:
        world = GripperWorld(skin=skin, dt=dt, seed=seed)
    try:
        cfg = world.skin_cfg
        dt = world.dt
        world.reset(spec)
        n = int(round(duration_s / dt))
        ntax = cfg.rows * cfg.cols
        # stacked (T, digit, taxel) buffers filled straight from the skin's arrays
        keys = {"normal_n": "normal", "shear_x_n": "shear_x", "shear_y_n": "shear_y",
                "contact": "contact", "slipping": "slipping"}
        buf = {k: np.zeros((n, 2, ntax), bool if k in ("contact", "slipping") else np.float32)
               for k in keys}
        t = np.zeros(n)
        z = np.zeros(n)
        gf = np.zeros(n)
        lf = np.zeros(n)
        table = np.zeros(n, bool)
        cn = np.zeros((n, 2))
        ct = np.zeros((n, 2, 2))
        sf = np.zeros((n, 2))
        sk = world.skin
        params = _profile_params(spec)
        bn, bx, by, bc, bs = (buf[k] for k in keys)
        wall0 = time.perf_counter()
        for i in range(n):
            cmd = lift_command(i * dt, spec, slip_perturbation, params)
            r = world.step(cmd)
            t[i] = r.t
            z[i] = r.object_position[2]
            gf[i] = cmd.grip_force_n
            lf[i] = cmd.load_force_thumb_n + cmd.load_force_finger_n
            table[i] = r.object_table_contact
            bn[i] = sk.normal
            bx[i] = sk.shear_x
            by[i] = sk.shear_y
            bc[i] = sk.contact
            bs[i] = sk.slipping
            cn[i] = sk.force_n
            ct[i] = sk.force_t
            sf[i] = sk.slip_fraction()
        wall = time.perf_counter() - wall0
        shape = (n, cfg.rows, cfg.cols)
        arr = {k: {d: buf[k][:, j].reshape(shape) for j, d in enumerate(DIGITS)} for k in keys}
        rec = LiftRecord(t=t, object_z=z, grip_force_n=gf, load_force_n=lf,
                         contact_normal_n={d: cn[:, j] for j, d in enumerate(DIGITS)},
                         contact_tangential_n={d: ct[:, j] for j, d in enumerate(DIGITS)},
                         slip_fraction={d: sf[:, j] for j, d in enumerate(DIGITS)},
                         table_contact=table, dt=dt, spec=spec, skin=cfg, wall_time_s=wall,
                         time_physics_s=world.time_physics, time_skin_s=world.time_skin,
                         **arr)
        rec.events = _detect_events(rec, slip_perturbation)
        return rec
    finally:
        if own:
            world.close()
