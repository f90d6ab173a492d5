"""A scripted lift run in the simulated world and recorded step by step.

:func:`scripted_lift` drives :class:`GripperWorld` with the open-loop profile of
:mod:`dexgrip_ros.control.scripted` and returns a :class:`LiftRecord`: every
step's taxel forces, contact state, object height and commands, with the events
detected from the simulated state (:mod:`dexgrip_ros.control.events`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dexgrip_ros.control.events import detect_events
from dexgrip_ros.control.scripted import T_END, check_grip_feasible, lift_command, profile_params
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.sim.kernels import S_FN, S_FTX, S_SLIP
from dexgrip_ros.sim.skin import SkinConfig
from dexgrip_ros.sim.world import N_SKIN_SUMS, V_CENTRE, V_SKIN, GripperWorld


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



def scripted_lift(spec: ObjectSpec | None = None, skin: SkinConfig | None = None,
                  dt: float = 1e-3, slip_perturbation: bool = False, seed: int = 0,
                  world: GripperWorld | None = None, duration_s: float = T_END) -> LiftRecord:
    """Run the scripted lift of ``spec`` (default: 0.2 kg plastic box) and record it."""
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
        # every step's packed result copied into stacked buffers (three copies a step)
        forces = np.zeros((n, 3, 2, ntax), np.float32)   # normal, shear x, shear y
        flags = np.zeros((n, 2, 2, ntax), bool)           # contact, slipping
        values = np.zeros((n, V_SKIN + N_SKIN_SUMS * 2))
        t = np.zeros(n)
        gf = np.zeros(n)
        lf = np.zeros(n)
        table = np.zeros(n, bool)
        params = profile_params(spec)
        wall0 = time.perf_counter()
        for i in range(n):
            cmd = lift_command(i * dt, spec, slip_perturbation, params)
            r = world.step(cmd)
            forces[i] = r.taxel_forces
            flags[i] = r.taxel_flags
            values[i] = r.values
            t[i] = r.t
            table[i] = r.object_table_contact
            gf[i] = cmd.grip_force_n
            lf[i] = cmd.load_force_thumb_n + cmd.load_force_finger_n
        wall = time.perf_counter() - wall0
        shape = (n, cfg.rows, cfg.cols)

        def per_digit(block: np.ndarray, k: int) -> dict[str, np.ndarray]:
            return {d: block[:, k, j].reshape(shape) for j, d in enumerate(DIGITS)}

        def skin_sum(col: int, width: int = 1) -> dict[str, np.ndarray]:
            o = V_SKIN + col
            return {d: values[:, o + N_SKIN_SUMS * j] if width == 1 else
                    values[:, o + N_SKIN_SUMS * j:o + N_SKIN_SUMS * j + width]
                    for j, d in enumerate(DIGITS)}

        rec = LiftRecord(t=t, object_z=values[:, V_CENTRE + 2], grip_force_n=gf,
                         load_force_n=lf,
                         normal_n=per_digit(forces, 0), shear_x_n=per_digit(forces, 1),
                         shear_y_n=per_digit(forces, 2), contact=per_digit(flags, 0),
                         slipping=per_digit(flags, 1),
                         contact_normal_n=skin_sum(S_FN),
                         contact_tangential_n=skin_sum(S_FTX, 2),
                         slip_fraction=skin_sum(S_SLIP),
                         table_contact=table, dt=dt, spec=spec, skin=cfg, wall_time_s=wall,
                         time_physics_s=world.time_physics, time_skin_s=world.time_skin)
        rec.events = detect_events(rec, slip_perturbation)
        return rec
    finally:
        if own:
            world.close()
