"""The open-loop scripted lift: grip, load, lift-off, hold, replace, release.

A fixed-force controller: the force and arm profile is a function of time
scaled to the object's weight and friction, which the script is *told* (so it
is an oracle baseline, not a controller of unknown objects). It drives the
simulator benchmark, the afferent experiments, the demo and, later, the
fixed-force baselines of the object suite. Forces rise in parallel (grip =
preload + SAFETY x load / mu, thesis l. 159-170) along minimum-jerk eases, so
the script puts no kinks into the forces.
"""

from __future__ import annotations

import math

from dexgrip_ros.core.command import MAX_FORCE_N, GripCommand
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.errors import UserError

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


def profile_params(spec: ObjectSpec) -> tuple[float, float, float]:
    mats = spec.face_materials.values()
    return (spec.weight_n, min(m.mu_static for m in mats), min(m.mu_dynamic for m in mats))


def check_grip_feasible(spec: ObjectSpec) -> float:
    """The script's peak grip force for ``spec`` (N); UserError if the actuators can't.

    The grip peaks with the load: preload + SAFETY x LOAD_PEAK x weight / mu.
    """
    W, mu, _ = profile_params(spec)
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
    W, mu, mu_d = params or profile_params(spec)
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
