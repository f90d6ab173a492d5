"""Slip, in-loop protocol, the data: features and trials (cached by parameters and code).

What the controller needs every tick, per digit, from what a real hand has: the
spikes of that digit's afferents in a short recent window. Not the thesis's
central line (whose spikes hold almost nothing at a slow load, docs/ESTIMATION.md):
every unit of the digit, counted per class (FA-I, SA-I, FA-II, SA-II) and per
radius region from the pad's apex (centre < 3 mm, 3-6 mm, periphery >= 6 mm), in
the two 10 ms halves of a 20 ms window: 4 x 3 x 2 = 24 counts, log1p-compressed
(a slip's FA-I burst is hundreds of spikes, the hold's background 0-3). With them
the digit's taxel forces at the tick's end (:func:`force_features`: totals and the
shares of taxels near the largest |q|/p) and a memory of the total force over the
last ticks (:func:`memory_features`: P and |Q|/P against their extremes over 5, 15
and 50 ticks and since the reset; the slip annulus is history-dependent).

Trials (:func:`loop_trial`) are scripted lifts of the simulator world driven by
the profile of :mod:`dexgrip_ros.control.scripted` (``lift_command``) with, per
trial, a random mu (0.2-1.2, mu_d <= mu_s), mass, load rate (the script's clock
runs 0.6-1.6 x during the load ramp) and a grip drop in the hold (none, a partial
drop to 40-95 % of the slip limit, or a gross slip to 10-40 %; 20-80 ms, at a
random time); and, in a share of the lifts, the phase controller's way of holding
(:func:`controller_grip`: the preload's 6 N press, the grip law (1 + margin) x load /
mu_s with the hold's margin settling toward a drawn 5-60 %), which the script's
lift never shows and the controller runs the estimator on. The spikes come from
:class:`AfferentPopulation`. Target = the
ground-truth slipping share (slipping / contact taxels of the digit) at the
tick's last step; the simulator's flags are read only there.

The same :func:`unit_channels`, :func:`window_features`, :func:`force_features` and
:func:`memory_features` make the network's input in the dataset and in
:class:`dexgrip_ros.estimation.loop.LoopSlipEstimator`, the run-time core of the
estimator node. The cache's code version is the datasets' plus this module's
source (the model, metrics and estimator live in ``loop.py``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import datasets

PROTOCOL = "loop"
#: Default generating parameters of the loop dataset.
LOOP: dict[str, Any] = {
    "task": "slip", "protocol": PROTOCOL,
    "n_trials": 1500, "seed": 0,
    "mu": [0.2, 1.2], "mu_dynamic_share": [0.8, 1.0], "mass_kg": [0.05, 1.0],
    "load_rate_scale": [0.6, 1.6],
    # grip drop in the hold: kind probabilities (none, partial, gross), share of the
    # slip limit (hold load / mu_d) the grip drops to, duration, start (script clock)
    "drop_p": [0.25, 0.55, 0.20], "partial_share": [0.4, 0.95], "gross_share": [0.1, 0.4],
    "drop_s": [0.02, 0.08], "drop_start_s": [1.0, 1.4], "drop_fall_s": [0.0, 0.02],
    # the phase controller's way of holding, which the script's does not have
    # (docs/ESTIMATION.md, "The controller's lifts"): in a share of the lifts the
    # preload's press (control/preload.py: to 6 N over 0.1 s, held 20 ms) from
    # press_start_s (the digits touch at about 53 ms), relaxing onto the grip in
    # press_relax_s (PhaseParams' preload_relax_s); in a share the controller's grip
    # law (1 + margin) x load / mu_s from the load ramp on, its margin safety_margin
    # (PhaseParams') until the arm stops, then settling toward m (drawn from
    # hold_margin) with the time constant hold_decay_s (controller_grip)
    "press_p": 0.5, "press_start_s": 0.06, "press_relax_s": 0.10,
    "hold_margin_p": 0.6, "hold_margin": [0.05, 1.0], "hold_decay_s": 0.3,
    # on a face narrowing upward the controller's law keeps a margin on the friction
    # (PhaseParams' taper_friction_margin): the lifts' drawn margin is also one on the
    # friction there (controller_grip)
    "taper_friction_margin": True,
    "safety_margin": 0.2, "grip_floor_n": 0.3,
    # objects the uniform flat box does not show (the suite's, docs/ESTIMATION.md "Two
    # faces, tapers, offset centres"), drawn by a generator of their own after the rest
    # (shape_conditions): in a share of the lifts one digit's face (which one at random)
    # on another mu (its mu_d share drawn again); in a share the grip faces tapered by
    # taper_deg (the script and the controller's law read the tapered face's slip
    # ratio); in a share the centre of mass offset along x and z (mm)
    "faces_p": 0.25, "faces_mu": [0.2, 1.2],
    "taper_p": 0.25, "taper_deg": [-20.0, 20.0],
    "com_p": 0.10, "com_x_mm": [-15.0, 15.0], "com_z_mm": [-25.0, 25.0],
    "duration_s": 2.5,
    "tick_s": 0.010, "window_s": 0.020, "halves": 2,
    "regions_mm": [3.0, 6.0],
    "afferents": "digit-regions",
    # the digit's taxel forces at the tick's last sample, read by a 0.2 mN sensor
    "taxel_forces": True, "sensor_noise_n": 2e-4, "contact_n": 5e-3,
    "ratio_levels": [0.98, 0.95, 0.9, 0.8, 0.6],
    # a memory of the digit's total force: P and |Q|/P at the ends of the ticks since the
    # reset, read against their extremes over the last w ticks (memory_features)
    "memory_ticks": [5, 15, 50],
}
N_CLASSES = 4


# ------------------------------------------------------------------ features
def unit_channels(unit_class: np.ndarray, x_m: np.ndarray, y_m: np.ndarray,
                  params: dict[str, Any]) -> np.ndarray:
    """Channel of every unit: class x radius region (``regions_mm`` edges)."""
    r_mm = np.hypot(np.asarray(x_m, float), np.asarray(y_m, float)) * 1e3
    region = np.searchsorted(np.asarray(params["regions_mm"], float), r_mm, side="right")
    n_reg = len(params["regions_mm"]) + 1
    cls = np.asarray(unit_class).astype(np.int64)
    if cls.size and (cls.min() < 0 or cls.max() >= N_CLASSES):
        raise UserError(f"unexpected unit table: class codes must be 0..{N_CLASSES - 1}")
    return cls * n_reg + region


def n_channels(params: dict[str, Any]) -> int:
    return N_CLASSES * (len(params["regions_mm"]) + 1)


def window_bins(params: dict[str, Any], dt: float) -> int:
    w = int(round(params["window_s"] / dt))
    if w < params["halves"] or w % params["halves"]:
        raise UserError(f"loop window: {params['window_s']:g} s at dt {dt:g} s is not "
                        f"{params['halves']} whole halves")
    return w


def window_features(bins: np.ndarray, ends: np.ndarray, W: int, halves: int) -> np.ndarray:
    """Features at bins ``ends`` from per-bin channel counts ``bins`` [T, C].

    The ``W`` bins up to and including each end, in ``halves`` equal parts (oldest
    first), summed per channel and log1p-compressed: [len(ends), halves * C].
    Bins before the start count as empty.
    """
    cs = np.zeros((bins.shape[0] + 1, bins.shape[1]))
    np.cumsum(bins, axis=0, dtype=np.float64, out=cs[1:])
    h = W // halves
    hi = ends[:, None] + 1 - (halves - 1 - np.arange(halves))[None, :] * h   # [E, halves]
    parts = cs[np.maximum(hi, 0)] - cs[np.maximum(hi - h, 0)]                # [E, halves, C]
    return np.log1p(parts.reshape(ends.size, -1))


def force_features(normal: np.ndarray, shear_x: np.ndarray, shear_y: np.ndarray,
                   params: dict[str, Any]) -> np.ndarray:
    """Features of taxel frames [K, rows, cols] (one frame per tick): [K, 5 + levels].

    Slipping taxels carry |q| = mu_d p, sticking ones less, so the share of contact
    taxels whose |q|/p is within a fraction of the digit's largest ratio reads the
    slip annulus without knowing mu; with it the digit's total P, |Q|, |Q|/P, the
    largest ratio and log1p of the contact taxels (p > ``contact_n``).
    """
    K = normal.shape[0]
    p = normal.reshape(K, -1).astype(np.float64)
    qx = shear_x.reshape(K, -1).astype(np.float64)
    qy = shear_y.reshape(K, -1).astype(np.float64)
    con = p > params["contact_n"]
    P = np.maximum(p, 0.0).sum(axis=1)
    Q = np.hypot(qx.sum(axis=1), qy.sum(axis=1))
    ratio = np.divide(np.sqrt(qx * qx + qy * qy), p, out=np.zeros_like(p), where=con)
    rmax = ratio.max(axis=1, initial=0.0)
    nc = con.sum(axis=1)
    # ratio is 0 off contact, so with rmax > 0 "ratio >= level x rmax" counts contact taxels
    thr = np.asarray(params["ratio_levels"], np.float64)[None, :] * rmax[:, None]
    near = (ratio[:, :, None] >= thr[:, None, :]).sum(axis=1) * (rmax[:, None] > 0)
    head = np.stack([P, Q, Q / np.maximum(P, params["contact_n"]), rmax, np.log1p(nc)], axis=1)
    return np.concatenate([head, near / np.maximum(nc, 1)[:, None]], axis=1)


def force_head(normal: np.ndarray, shear_x: np.ndarray, shear_y: np.ndarray,
               params: dict[str, Any]) -> np.ndarray:
    """The digit's total P and |Q|/P of taxel frames [K, rows, cols]: [K, 2].

    The same P and |Q|/P as :func:`force_features` (its first and third columns).
    """
    K = normal.shape[0]
    P = np.maximum(normal.reshape(K, -1).astype(np.float64), 0.0).sum(axis=1)
    Q = np.hypot(shear_x.reshape(K, -1).astype(np.float64).sum(axis=1),
                 shear_y.reshape(K, -1).astype(np.float64).sum(axis=1))
    return np.stack([P, Q / np.maximum(P, params["contact_n"])], axis=1)


def memory_features(heads: np.ndarray, params: dict[str, Any],
                    current: np.ndarray | None = None) -> np.ndarray:
    """A memory of the total force: features at every row of ``heads`` [K, 2].

    ``heads``: :func:`force_head` at the ends of consecutive ticks from the reset on
    (oldest first). Row k: P and |Q|/P of tick k less their largest value since the
    reset; the largest |Q|/P since the reset; and for every w of ``memory_ticks``, P and
    |Q|/P less their largest and their smallest value over ticks k - w .. k. Why: the
    slip annulus is history-dependent (Mindlin-Deresiewicz): a grip or a load that fell
    and came back leaves the contact sticking at the same P and Q at which a monotonic
    load leaves an annulus slipping. With ``current`` [2] (a frame between tick ends):
    the features of that frame after all the ticks of ``heads`` -- one row.
    """
    h = np.asarray(heads, np.float64).reshape(-1, 2)
    if current is not None:
        h = np.concatenate([h, np.asarray(current, np.float64).reshape(1, 2)])
    K = h.shape[0]
    top = np.maximum.accumulate(h, axis=0) if K else h
    cols = [h - top, top[:, 1:2]]
    for w in params["memory_ticks"]:
        w = int(w)
        # extremes over the last w + 1 rows (those available): pad with the first row
        pad = np.concatenate([np.repeat(h[:1], w, axis=0), h]) if K else h
        win = np.lib.stride_tricks.sliding_window_view(pad, w + 1, axis=0)   # [K, 2, w+1]
        cols += [h - win.max(axis=2), h - win.min(axis=2)]
    out = np.concatenate(cols, axis=1)
    return out[-1:] if current is not None else out


def n_memory(params: dict[str, Any]) -> int:
    return 3 + 4 * len(params.get("memory_ticks") or ()) if params.get("memory_ticks") else 0


def feature_names(params: dict[str, Any]) -> list[str]:
    from dexgrip_ros.afferents.model import CLASS_NAMES

    edges = [0.0, *params["regions_mm"], math.inf]
    regs = [f"r{a:g}-{b:g}mm" for a, b in zip(edges[:-1], edges[1:], strict=True)]
    names = [f"log1p {CLASS_NAMES[c]}[{r}]@half{j}" for j in range(params["halves"])
             for c in range(N_CLASSES) for r in regs]
    if params.get("taxel_forces"):
        names += ["P", "|Q|", "|Q|/P", "max |q|/p", "log1p contact taxels"]
        names += [f"share |q|/p >= {f:g} max" for f in params["ratio_levels"]]
    if params.get("memory_ticks"):
        names += ["P - max P", "|Q|/P - max |Q|/P", "max |Q|/P"]
        for w in params["memory_ticks"]:
            names += [f"P - max{w} P", f"|Q|/P - max{w} |Q|/P",
                      f"P - min{w} P", f"|Q|/P - min{w} |Q|/P"]
    return names


def n_features(params: dict[str, Any]) -> int:
    n = params["halves"] * n_channels(params)
    if not params.get("taxel_forces"):
        return n
    return n + 5 + len(params["ratio_levels"]) + n_memory(params)


# ------------------------------------------------------------------ trials
def trial_conditions(params: dict[str, Any], k: int) -> dict[str, Any]:
    """The random conditions of trial ``k`` (seeded by the set's seed and ``k``)."""
    from dexgrip_ros.control.scripted import check_grip_feasible
    from dexgrip_ros.core.materials import Material
    from dexgrip_ros.core.objects import ObjectSpec

    rng = np.random.default_rng(np.random.SeedSequence([int(params["seed"]), int(k), 7]))
    u = lambda lohi: float(rng.uniform(*lohi))  # noqa: E731
    while True:
        mu = round(u(params["mu"]), 4)
        mu_d = round(mu * u(params["mu_dynamic_share"]), 4)
        mass = round(u(params["mass_kg"]), 4)
        spec = ObjectSpec(material=Material.uniform(mu, f"mu={mu:g}", 1000.0, mu_d),
                          mass_kg=mass, name=f"loop-{k}")
        try:
            check_grip_feasible(spec)
            break
        except UserError:
            continue
    shape = shape_conditions(params, k, spec)
    if shape is not None:
        spec = shape["spec"]
    kind = int(rng.choice(3, p=params["drop_p"]))
    share = u(params["partial_share"] if kind == 1 else params["gross_share"])
    cond = {"k": int(k), "mu": mu, "mu_dynamic": mu_d, "mass_kg": mass,
            "load_rate_scale": u(params["load_rate_scale"]),
            "drop": ("none", "partial", "gross")[kind], "drop_share": share,
            "drop_start_s": u(params["drop_start_s"]), "drop_s": u(params["drop_s"]),
            "drop_fall_s": u(params["drop_fall_s"]),
            "afferent_seed": datasets.trial_seed(mu, int(params["seed"]) * 100000 + k, 1),
            "sim_seed": datasets.trial_seed(mu, int(params["seed"]) * 100000 + k, 0),
            "spec": spec, "params": params}
    cond.update(shape_summary(spec))
    # drawn after the rest: a set without these keys draws the same lifts, with neither
    cond["press"] = bool(params.get("press_p")) and bool(rng.random() < params["press_p"])
    cond["hold_margin"] = u(params["hold_margin"]) if params.get("hold_margin_p") and \
        rng.random() < params["hold_margin_p"] else None
    return cond


def shape_summary(spec) -> dict[str, Any]:
    """The faces' mu, taper and centre-of-mass offset of a lift's object (trial table)."""
    f = spec.face_materials
    return {"mu_thumb": f["thumb"].mu_static, "mu_finger": f["finger"].mu_static,
            "mu_d_thumb": f["thumb"].mu_dynamic, "mu_d_finger": f["finger"].mu_dynamic,
            "taper_deg": float(spec.surface_angle_deg),
            "com_x_mm": float(spec.com_offset_m[0]) * 1e3,
            "com_z_mm": float(spec.com_offset_m[2]) * 1e3}


def lift_profile(spec) -> tuple[float, float, float]:
    """(weight, mu_s, mu_d) the lift's grip is computed from.

    The script's profile (``scripted.profile_params``: the slipperier face), on a
    tapered object the mu whose
    flat slip ratio 1 / mu is the tapered face's grip / load ratio (thesis §4.4, the
    controller's ``phase.shape_ratio``, computed here so that the data's code version
    covers it; 0 where the face cannot carry load). Flat faces: ``profile_params``
    itself, bit for bit.
    """
    from dexgrip_ros.control.scripted import profile_params

    W, mu, mu_d = profile_params(spec)
    if spec.surface_angle_deg == 0.0:
        return W, mu, mu_d
    return W, tapered_mu(mu, spec.alpha_rad), tapered_mu(mu_d, spec.alpha_rad)


def tapered_mu(mu: float, alpha_rad: float) -> float:
    """The flat face's mu whose slip ratio is a face's of ``mu`` at ``alpha_rad``.

    1 / shape_ratio(1 / mu) = (c - s / mu) / (c / mu + s); 0 where it carries no load.
    """
    c, s = math.cos(alpha_rad), math.sin(alpha_rad)
    sr = 1.0 / mu
    return max(0.0, (c - sr * s) / (sr * c + s))


def lift_feasible(spec) -> bool:
    """Whether the script's peak grip on ``spec`` is within the actuators' limit.

    ``scripted.check_grip_feasible`` with the tapered faces' mu (:func:`lift_profile`).
    """
    from dexgrip_ros.control.scripted import LOAD_PEAK, MAX_FORCE_N, PRELOAD_N, SAFETY

    W, mu, mu_d = lift_profile(spec)
    return min(mu, mu_d) > 1e-6 and PRELOAD_N + SAFETY * LOAD_PEAK * W / mu <= MAX_FORCE_N


def shape_conditions(params: dict[str, Any], k: int, spec) -> dict[str, Any] | None:
    """Two faces, taper and centre of mass of trial ``k`` (None: none of the keys).

    Drawn by a generator of its own (seeded by the set's seed, ``k`` and 11) after the
    lift's mu and mass, so those and every other draw are the same as without them; the
    three are drawn again together (at most 100 times, then none) while the script's
    grip (:func:`lift_feasible`) would pass the actuators' limit. Two faces: one digit
    (at random) on a face of mu from ``faces_mu`` (mu_d = a ``mu_dynamic_share`` of it);
    taper: ``taper_deg`` (rounded to 0.1 deg); centre of mass: ``com_x_mm``, ``com_z_mm``
    (rounded to 0.1 mm).
    """
    import dataclasses

    from dexgrip_ros.core.materials import Material

    if not any(params.get(p) for p in ("faces_p", "taper_p", "com_p")):
        return None
    rng = np.random.default_rng(np.random.SeedSequence([int(params["seed"]), int(k), 11]))
    u = lambda lohi: float(rng.uniform(*lohi))  # noqa: E731
    for _ in range(100):
        kw: dict[str, Any] = {}
        if params.get("faces_p") and rng.random() < params["faces_p"]:
            mu = round(u(params["faces_mu"]), 4)
            mu_d = round(mu * u(params["mu_dynamic_share"]), 4)
            other = Material.uniform(mu, f"mu={mu:g}", 1000.0, mu_d)
            if rng.random() < 0.5:      # the thumb's face odd, the finger's the lift's
                kw.update(material=other, material_finger=spec.material)
            else:
                kw.update(material_finger=other)
        if params.get("taper_p") and rng.random() < params["taper_p"]:
            kw["surface_angle_deg"] = round(u(params["taper_deg"]), 1)
        if params.get("com_p") and rng.random() < params["com_p"]:
            kw["com_offset_m"] = (round(u(params["com_x_mm"]), 1) * 1e-3, 0.0,
                                  round(u(params["com_z_mm"]), 1) * 1e-3)
        out = dataclasses.replace(spec, **kw).validate() if kw else spec
        if lift_feasible(out):
            return {"spec": out}
    return {"spec": spec}


def script_clock(t: float, rate: float) -> float:
    """The scripted profile's time at world time ``t``: ``rate`` x during the load ramp."""
    from dexgrip_ros.control.scripted import T_LOAD, T_LOAD_END

    if t <= T_LOAD:
        return t
    ramp = (T_LOAD_END - T_LOAD) / rate     # world time the load ramp takes
    if t <= T_LOAD + ramp:
        return T_LOAD + (t - T_LOAD) * rate
    return T_LOAD_END + (t - T_LOAD - ramp)


def trial_command(t: float, cond: dict[str, Any], profile) -> tuple[Any, float]:
    """The command at world time ``t`` and its script time: the profile, then the drop."""
    import dataclasses

    from dexgrip_ros.control.scripted import lift_command

    ts = script_clock(t, cond["load_rate_scale"])
    cmd = lift_command(ts, cond["spec"], False, profile)
    if cond.get("press") or cond.get("hold_margin") is not None:
        cmd = dataclasses.replace(cmd, grip_force_n=controller_grip(ts, cmd, cond, profile))
    if cond["drop"] != "none":
        t0, t1 = cond["drop_start_s"], cond["drop_start_s"] + cond["drop_s"]
        if t0 <= ts < t1:
            W, _mu, mu_d = profile
            low = cond["drop_share"] * 0.5 * W / mu_d   # share of the hold's slip limit
            fall = cond["drop_fall_s"]
            a = 1.0 if fall <= 0 else min(1.0, (ts - t0) / fall)
            g = cmd.grip_force_n + a * (low - cmd.grip_force_n)
            cmd = dataclasses.replace(cmd, grip_force_n=min(cmd.grip_force_n, g))
    return cmd, ts


def controller_grip(ts: float, cmd, cond: dict[str, Any], profile) -> float:
    """The grip at script time ``ts`` with the trial's hold margin and press.

    Hold margin (``cond["hold_margin"]`` = m): from the load ramp's start until the
    release, the phase controller's grip law instead of the script's: (1 + m(t)) x the
    digit's load / mu_s, never below ``grip_floor_n``, the script's 0.8 N preload
    relaxing onto it in ``press_relax_s``; m(t) = ``safety_margin`` until the arm stops,
    then decaying toward m with the time constant ``hold_decay_s`` (the controller's
    hold, whose grip settles toward the slip limit). On a face narrowing upward, with
    ``taper_friction_margin``, at least the grip of a face (1 + m(t)) x slipperier
    (the margin on the friction, as the controller's ``taper_friction_margin`` floor:
    near the friction cone a grip margin is a friction margin of a few per cent); the
    grip at most the actuators' ``MAX_FORCE_N``. Press (``cond["press"]``): the
    preload's ramp to ``PreloadParams.peak_n`` from ``press_start_s`` over its
    ``ramp_s``, held ``settle_s``, then relaxing linearly onto that grip in
    ``press_relax_s``.
    """
    from dexgrip_ros.control.preload import PreloadParams
    from dexgrip_ros.control.scripted import (
        MAX_FORCE_N,
        PRELOAD_N,
        T_HOLD,
        T_LOAD,
        T_RELEASE,
        UNLOAD_S,
    )

    p = cond["params"]
    g = cmd.grip_force_n
    relax = p["press_relax_s"]
    m = cond.get("hold_margin")
    if m is not None and ts >= T_LOAD:
        if ts < T_RELEASE + UNLOAD_S:
            _W, mu, _mu_d = profile
            lf = max(cmd.load_force_thumb_n, cmd.load_force_finger_n)
            m0 = p["safety_margin"]
            mt = m0 if ts < T_HOLD else m + (m0 - m) * math.exp(-(ts - T_HOLD) /
                                                                p["hold_decay_s"])
            ratio = (1.0 + mt) / mu
            spec = cond["spec"]
            if p.get("taper_friction_margin") and spec.surface_angle_deg > 0.0:
                # a face narrowing upward: the margin on the friction (the controller's
                # taper_friction_margin, here the drawn margin), not only on the grip
                tm = tapered_mu(min(f.mu_static for f in spec.face_materials.values())
                                / (1.0 + mt), spec.alpha_rad)
                ratio = max(ratio, 1.0 / tm if tm > 0.0 else math.inf)
            g = max(p["grip_floor_n"], min(ratio * lf, MAX_FORCE_N),
                    PRELOAD_N * (1.0 - min(1.0, (ts - T_LOAD) / relax)))
        else:
            g = min(g, p["grip_floor_n"])
    if cond.get("press"):
        pre = PreloadParams()
        t0 = p["press_start_s"]
        t1, t2 = t0 + pre.ramp_s, t0 + pre.ramp_s + pre.settle_s
        if t0 <= ts < t1:
            g = max(g, g + (pre.peak_n - g) * (ts - t0) / pre.ramp_s)
        elif t1 <= ts < t2:
            g = max(g, pre.peak_n)
        elif t2 <= ts < t2 + relax:
            g = max(g, pre.peak_n + (g - pre.peak_n) * (ts - t2) / relax)
    return g


def simulate(cond: dict[str, Any], duration_s: float, noise_n: float | None = None):
    """Run the trial's lift in the world: per-step taxel forces, flags, script times."""
    from dexgrip_ros.sim.skin import SkinConfig
    from dexgrip_ros.sim.world import GripperWorld

    skin = SkinConfig(noise_n=noise_n) if noise_n is not None else None
    world = GripperWorld(skin=skin, seed=cond["sim_seed"])
    try:
        world.reset(cond["spec"])
        n = int(round(duration_s / world.dt))
        cfg = world.skin_cfg
        ntax = cfg.rows * cfg.cols
        forces = np.zeros((n, 3, 2, ntax), np.float32)
        flags = np.zeros((n, 2, 2, ntax), bool)
        ts = np.zeros(n)
        profile = lift_profile(cond["spec"])
        for i in range(n):
            cmd, ts[i] = trial_command(i * world.dt, cond, profile)
            r = world.step(cmd)
            forces[i] = r.taxel_forces
            flags[i] = r.taxel_flags
        return forces, flags, ts, world.dt, cfg
    finally:
        world.close()


def features_from_forces(normal: np.ndarray, shear_x: np.ndarray, shear_y: np.ndarray,
                         dt: float, pitch_m: float, seed: int, ends: np.ndarray,
                         params: dict[str, Any]) -> np.ndarray:
    """One digit's taxel forces [T, rows, cols] -> afferent spikes -> features at ``ends``."""
    from dexgrip_ros.afferents.model import AfferentPopulation

    pop = AfferentPopulation(normal.shape[1], normal.shape[2], pitch_m=pitch_m, dt=dt,
                             seed=seed)
    block = pop.process(normal, shear_x, shear_y, t0=0.0)
    ch = unit_channels(pop.units["cls"], pop.units["x_m"], pop.units["y_m"], params)
    bins = np.zeros((block.n_bins, n_channels(params)))
    np.add.at(bins, (block.bin_index, ch[block.unit_index]), 1.0)
    return window_features(bins, ends, window_bins(params, dt), params["halves"])


def loop_trial(params: dict[str, Any], k: int) -> dict[str, Any]:
    """Trial ``k``: a pattern per digit and tick in contact (features, share, side data)."""
    from dexgrip_ros.control.scripted import T_HOLD, T_REPLACE
    from dexgrip_ros.core.constants import DIGITS

    cond = trial_conditions(params, k)
    forces, flags, ts, dt, cfg = simulate(cond, params["duration_s"],
                                          params.get("sensor_noise_n"))
    T = forces.shape[0]
    per_tick = int(round(params["tick_s"] / dt))
    ends = np.arange(per_tick - 1, T, per_tick)
    shape = (T, cfg.rows, cfg.cols)
    # steady hold (for false alarms): the script's hold, clear of the arm's stop and of
    # the drop and its aftermath (150 ms)
    hold = (ts[ends] >= T_HOLD + 0.05) & (ts[ends] < T_REPLACE)
    if cond["drop"] != "none":
        t0 = cond["drop_start_s"]
        hold &= ~((ts[ends] >= t0) & (ts[ends] < t0 + cond["drop_s"] + 0.15))
    out: dict[str, list] = {k_: [] for k_ in ("X", "y", "digit", "tick", "contact", "hold")}
    for j, _d in enumerate(DIGITS):
        fz, fx, fy = (forces[:, c, j].reshape(shape) for c in range(3))
        X = features_from_forces(fz, fx, fy, dt, cfg.pitch_m, cond["afferent_seed"] + j,
                                 ends, params)
        if params.get("taxel_forces"):
            parts = [X, force_features(fz[ends], fx[ends], fy[ends], params)]
            if params.get("memory_ticks"):      # every tick from the start, then kept
                parts.append(memory_features(force_head(fz[ends], fx[ends], fy[ends],
                                                        params), params))
            X = np.concatenate(parts, 1)
        con = flags[ends, 0, j]
        c = con.sum(axis=1)
        s = (con & flags[ends, 1, j]).sum(axis=1)
        keep = c > 0
        out["X"].append(X[keep])
        out["y"].append(s[keep] / c[keep])
        out["digit"].append(np.full(int(keep.sum()), j, np.int8))
        out["tick"].append(np.flatnonzero(keep).astype(np.int32))
        out["contact"].append(c[keep].astype(np.int16))
        out["hold"].append(hold[keep])
    res = {k_: np.concatenate(v) for k_, v in out.items()}
    res["cond"] = {k_: v for k_, v in cond.items() if k_ not in ("spec", "params")}
    return res


def _run(job: tuple[dict[str, Any], int]):
    params, k = job
    return k, loop_trial(params, k)


def code_version() -> str:
    """The datasets' code version and this module's source together."""
    h = hashlib.sha256(datasets.code_version().encode())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()[:16]


def generate(params: dict[str, Any], jobs: int | None = None) -> datasets.Dataset:
    """Simulate every trial of ``params`` in ``jobs`` processes (progress bar)."""
    n = int(params["n_trials"])
    work = [(params, k) for k in range(n)]
    jobs = max(1, min(jobs or os.cpu_count() or 1, n))
    parts = datasets.run_trials(_run, work, jobs, "slip loop dataset")
    trial = np.concatenate([np.full(o["y"].size, k, np.int32) for k, o in enumerate(parts)])
    conds = [o["cond"] for o in parts]
    trials = {"mu": np.array([c["mu"] for c in conds]),
              "seed": np.array([c["k"] for c in conds], np.int64),
              "object": np.array([f"box {c['mass_kg']:g} kg mu_d {c['mu_dynamic']:g}"
                                  for c in conds]),
              "protocol": np.array([PROTOCOL] * len(conds)),
              "drop": np.array([c["drop"] for c in conds]),
              "mass_kg": np.array([c["mass_kg"] for c in conds]),
              "load_rate_scale": np.array([c["load_rate_scale"] for c in conds]),
              "press": np.array([bool(c.get("press")) for c in conds]),
              "hold_margin": np.array([np.nan if c.get("hold_margin") is None
                                       else c["hold_margin"] for c in conds])}
    for key in ("mu_thumb", "mu_finger", "mu_d_thumb", "mu_d_finger", "taper_deg",
                "com_x_mm", "com_z_mm"):
        trials[key] = np.array([c[key] for c in conds], float)
    extra = {k_: np.concatenate([o[k_] for o in parts]) for k_ in
             ("digit", "tick", "contact", "hold")}
    return datasets.Dataset(np.concatenate([o["X"] for o in parts]).astype(np.float32),
                            np.concatenate([o["y"] for o in parts]).astype(np.float32),
                            trial, trials, params, extra, feature_names(params))


def default_params() -> dict[str, Any]:
    return json.loads(json.dumps(LOOP))


def get(params: dict[str, Any] | None = None, directory: Path | None = None,
        jobs: int | None = None, regenerate: bool = True,
        log: Callable[[str], None] | None = None) -> datasets.Dataset:
    """The loop dataset from the cache, (re)generated when missing or made otherwise."""
    return datasets.get(params or default_params(), directory, jobs, regenerate, log,
                        generator=generate, version=code_version())


