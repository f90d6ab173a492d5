"""The thesis's simulated experiments (§5.2, §5.3) on the simulator core.

- :func:`run_press`: press a flat object onto one fingertip in increments (§5.2);
  the shear pattern along the central line carries the friction signature.
- :func:`run_slip_ramp`: constant normal load, tangential displacement ramped to
  gross slip; slipping share of contact taxels against Cattaneo-Mindlin.
- :func:`run_same_ratio`: the same grip:load ratio on a 0.2 kg object for several
  mu (Fig. 5.29-5.31): which ones lift.

Each returns a JSON-able dict (lists, floats, bools); ``plot_*`` write PNG figures.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.cliutil import pyplot, save_figure
from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.constants import DIGITS, GRAVITY_MPS2
from dexgrip_ros.core.materials import MU_MAX, Material
from dexgrip_ros.core.objects import DEFAULT_SIZE_M, ObjectSpec
from dexgrip_ros.errors import UserError
from dexgrip_ros.sim.skin import SkinConfig, TaxelSkin
from dexgrip_ros.sim.world import GripperWorld

SLIP_RAMP_SKIN = SkinConfig(rows=29, cols=29, pitch_m=0.5e-3)
LIFT_THRESHOLD_M = 1e-3


def check_mu(mu: float, name: str = "mu") -> float:
    try:
        mu = float(mu)
    except (TypeError, ValueError):
        raise UserError(f"{name} must be a number, got {mu!r}") from None
    if not (math.isfinite(mu) and 0.0 < mu <= MU_MAX):
        raise UserError(f"{name} must be in (0, {MU_MAX:g}], got {mu:g}")
    return mu


def cattaneo_mindlin(q_over_mu_p: np.ndarray | float) -> np.ndarray:
    """Slipping share of the contact area, 1 - (1 - Q/muP)^(2/3), for a Hertz contact."""
    r = np.clip(np.asarray(q_over_mu_p, float), 0.0, 1.0)
    return 1.0 - (1.0 - r) ** (2.0 / 3.0)


def _plain(d: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, np.ndarray):
            out[k] = v.tolist()
        elif isinstance(v, np.generic):
            out[k] = v.item()
        elif isinstance(v, dict):
            out[k] = _plain(v)
        else:
            out[k] = v
    return out


# --------------------------------------------------------------------- press
def run_press(mu: float, increments: int = 100, seed: int = 0, skin: SkinConfig | None = None,
              depth_ratio: float = 0.1) -> dict[str, Any]:
    """§5.2: press a flat rigid face onto one pad in equal indentation increments.

    ``increments`` steps up to ``depth_ratio`` x pad radius (the thesis: 10 % of it).

    Returns per-increment taxel arrays ``normal_n``, ``shear_x_n``, ``shear_y_n``
    [K, rows, cols] (K = increments), ``contact``/``slipping``, the central-line
    profiles ``profile_normal_n`` / ``profile_shear_x_n`` [K, cols] (central row,
    longitudinal) and ``profile_shear_y_n`` [K, rows] (central column, transversal),
    ``normal_force_n`` [K] and ``dt`` (one increment per step).
    """
    mu = check_mu(mu)
    if not (isinstance(increments, (int, np.integer)) and 1 <= increments <= 10000):
        raise UserError(f"increments must be an integer in [1, 10000], got {increments!r}")
    if not (0.0 < depth_ratio <= 0.3):
        raise UserError(f"depth_ratio must be in (0, 0.3], got {depth_ratio!r}")
    cfg = (skin or SkinConfig()).validate()
    sk = TaxelSkin(cfg, n_digits=1, seed=seed)
    K = int(increments)
    depth = depth_ratio * cfg.radius_m
    shape = (K, cfg.rows, cfg.cols)
    normal, sx, sy = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    contact, slipping = np.zeros(shape, bool), np.zeros(shape, bool)
    force, sf = np.zeros(K), np.zeros(K)
    mu_a = np.array([mu])
    dt = 1e-3
    d_step = depth / K
    for k in range(K):
        sk.step(np.array([(k + 1) * d_step]), np.zeros((1, 2)), mu_a, mu_a, None, dt)
        fr = sk.frame(0)
        normal[k], sx[k], sy[k] = fr.normal_n, fr.shear_x_n, fr.shear_y_n
        contact[k], slipping[k] = fr.contact, fr.slipping
        force[k] = sk.force_n[0]
        sf[k] = sk.slip_fraction()[0]
    r0, c0 = cfg.rows // 2, cfg.cols // 2
    x = (np.arange(cfg.cols) - (cfg.cols - 1) / 2) * cfg.pitch_m
    y = (np.arange(cfg.rows) - (cfg.rows - 1) / 2) * cfg.pitch_m
    return _plain({
        "experiment": "press", "mu": mu, "increments": K, "seed": seed, "dt": dt,
        "rows": cfg.rows, "cols": cfg.cols, "pitch_m": cfg.pitch_m, "radius_m": cfg.radius_m,
        "depth_m": (np.arange(1, K + 1) * d_step), "normal_force_n": force,
        "slip_fraction": sf, "central_row": r0, "central_col": c0, "x_m": x, "y_m": y,
        "normal_n": normal, "shear_x_n": sx, "shear_y_n": sy,
        "contact": contact, "slipping": slipping,
        "profile_normal_n": normal[:, r0, :], "profile_shear_x_n": sx[:, r0, :],
        "profile_shear_y_n": sy[:, :, c0],
    })


# ----------------------------------------------------------------- slip ramp
def run_slip_ramp(mu: float, normal_n: float = 2.0, steps: int = 200, seed: int = 0,
                  skin: SkinConfig | None = None, mu_dynamic: float | None = None,
                  overshoot: float = 1.5) -> dict[str, Any]:
    """Constant normal load, tangential displacement ramped to gross slip.

    Normal load ``normal_n``; the tangential displacement (taxel x) is ramped in
    ``steps`` to ``overshoot`` x the displacement of gross slip.

    Per step: ``q_over_mu_p`` (Q / mu_s P), ``slip_fraction`` (slipping share of
    contact taxels), ``slip_fraction_area`` (exact area share from the 1-D MDR bed),
    ``cattaneo_mindlin``.  Also ``gross_slip_q_over_mu_p`` (peak Q / mu_s P),
    ``max_abs_error_cm`` over Q/muP in [0.1, 0.9], ``monotonic`` and
    ``first_slip_radius_ratio`` (radius of the first slipping taxels over a).
    Default grid: 29 x 29 at 0.5 mm, so that the contact holds some 400 taxels.
    Each step is 1 ms of skin time: with ``mu_dynamic`` < ``mu`` the slip weakening
    (``slip_weakening_s``) makes the result depend on ``steps``, not only on the travel.
    """
    mu = check_mu(mu)
    mu_d = mu if mu_dynamic is None else check_mu(mu_dynamic, "mu_dynamic")
    if not (isinstance(normal_n, (int, float)) and math.isfinite(normal_n)
            and 0.0 < normal_n <= 40.0):
        raise UserError(f"normal must be in (0, 40] N, got {normal_n!r}")
    if not (isinstance(steps, (int, np.integer)) and 10 <= steps <= 100000):
        raise UserError(f"steps must be an integer in [10, 100000], got {steps!r}")
    cfg = (skin or SLIP_RAMP_SKIN).validate()
    sk = TaxelSkin(cfg, n_digits=1, seed=seed)
    delta = cfg.indentation_for_force(normal_n)
    mu_s_a = np.array([mu])
    mu_d_a = None if mu_d == mu else np.array([mu_d])
    for k in range(1, 51):
        sk.step(np.array([delta * k / 50]), np.zeros((1, 2)), mu_s_a, mu_d_a)
    a = float(sk.contact_radius[0])
    if sk.contact[0].sum() < 20:
        raise UserError(f"slip-ramp: only {int(sk.contact[0].sum())} taxels in contact at "
                        f"{normal_n:g} N; use a finer pitch or a larger normal load")
    u_slip = mu * normal_n / (2.0 * a * cfg.G_star)   # Cattaneo-Mindlin gross-slip travel
    du = overshoot * u_slip / steps
    r_tax = np.hypot(*[g.ravel() for g in cfg.taxel_xy()])
    rows = []
    first_r = None
    for i in range(steps):
        sk.step(np.array([delta]), np.array([[du, 0.0]]), mu_s_a, mu_d_a)
        P = float(sk.force_n[0])
        Q = float(np.hypot(*sk.force_t[0]))
        sf = float(sk.slip_fraction()[0])
        if first_r is None and sf > 0:
            slip = sk.slipping[0] & sk.contact[0]
            first_r = float(r_tax[slip].min() / a)
        rows.append({"step": i, "displacement_m": (i + 1) * du, "tangential_n": Q,
                     "normal_n": P, "q_over_mu_p": Q / (mu * P), "slip_fraction": sf,
                     "slip_fraction_area": float(sk.area_slip_fraction()[0]),
                     "cattaneo_mindlin": float(cattaneo_mindlin(Q / (mu * P)))})
    q = np.array([r["q_over_mu_p"] for r in rows])
    s = np.array([r["slip_fraction"] for r in rows])
    band = (q >= 0.1) & (q <= 0.9)
    err = np.abs(s - cattaneo_mindlin(q))[band]
    return {"experiment": "slip-ramp", "mu": mu, "mu_dynamic": mu_d, "normal_n": normal_n,
            "seed": seed, "rows": cfg.rows, "cols": cfg.cols, "pitch_m": cfg.pitch_m,
            "contact_radius_m": a, "contact_taxels": int(sk.contact[0].sum()),
            "gross_slip_q_over_mu_p": float(q.max()),
            "max_abs_error_cm": float(err.max()) if err.size else None,
            "mean_abs_error_cm": float(err.mean()) if err.size else None,
            "monotonic": bool(np.all(np.diff(s) >= -1e-12)),
            "first_slip_radius_ratio": first_r, "steps": rows}


# ---------------------------------------------------------------- same ratio
def run_same_ratio(mus: Iterable[float] = (0.5, 0.7, 0.9), mass_kg: float = 0.2,
                   load_per_grip: float = 0.6, grip_max_n: float = 1.8, ramp_s: float = 0.5,
                   hold_s: float = 0.3, seed: int = 0, skin: SkinConfig | None = None,
                   sample_every: int = 5, sequential: bool = False,
                   observe: Callable[[float, int, Any], None] | None = None) -> dict[str, Any]:
    """Fig. 5.29-5.31: the same grip:load ratio for several mu.

    Grip and load forces rise in parallel at the same ratio (load per digit =
    ``load_per_grip`` x grip force) up to ``grip_max_n``, then hold, on a ``mass_kg``
    object whose faces have mu_s = mu_d = mu, for each mu.

    ``runs``: per mu ``lifted`` (object off the table at the end and risen by more
    than 1 mm; the actuator damping limits the rise speed), ``max_height_m``, the
    slipping share and the force ratio GF/LF over time (``t``, ``height_m``,
    ``slip_fraction``, ``force_ratio``) and the slip ratio 1/mu.
    ``sequential``: grip first, then load (§5.3: the grip rises to ``grip_max_n`` over
    the first half of the ramp, then the load to ``load_per_grip`` x ``grip_max_n``
    at constant grip, so the contact slips from its edge as Cattaneo-Mindlin; in the
    parallel rise at Q/P < mu nothing slips, Mindlin-Deresiewicz).
    ``observe(mu, step, result)``, if given, sees every step's
    :class:`~dexgrip_ros.sim.world.StepResult` (taxel frames included): the slip
    datasets of :mod:`dexgrip_ros.estimation` record this experiment through it.
    """
    mus = [check_mu(m) for m in mus]
    if not mus:
        raise UserError("same-ratio: give at least one mu")
    spec_kw = dict(size_m=DEFAULT_SIZE_M, mass_kg=mass_kg)
    runs = []
    world = GripperWorld(skin=skin, seed=seed)
    try:
        dt = world.dt
        n_ramp, n_hold = int(round(ramp_s / dt)), int(round(hold_s / dt))
        n_pre = int(round(0.15 / dt))
        for mu in mus:
            mat = Material.uniform(mu, f"mu={mu:g}")
            spec = ObjectSpec(material=mat, **spec_kw).validate()
            world.reset(spec)
            z0 = None
            ts, hs, sfs, frs = [], [], [], []
            for i in range(n_pre + n_ramp + n_hold):
                if i < n_pre:
                    gf, lf = 0.3, 0.0
                elif sequential:
                    x = (i - n_pre) / n_ramp
                    gf = 0.3 + (grip_max_n - 0.3) * min(1.0, 2.0 * x)
                    lf = load_per_grip * grip_max_n * min(1.0, max(0.0, 2.0 * x - 1.0))
                else:
                    gf = 0.3 + (grip_max_n - 0.3) * min(1.0, (i - n_pre) / n_ramp)
                    lf = load_per_grip * gf * min(1.0, (i - n_pre) / (0.2 * n_ramp))
                r = world.step(GripCommand(grip_force_n=gf, load_force_thumb_n=lf,
                                           load_force_finger_n=lf))
                if observe is not None:
                    observe(mu, i, r)
                if z0 is None:
                    z0 = float(r.object_position[2])
                if i % sample_every == 0:
                    ts.append(r.t)
                    hs.append(float(r.object_position[2]) - z0)
                    sfs.append(0.5 * (r.slip_fraction["thumb"] + r.slip_fraction["finger"]))
                    frs.append(gf / lf if lf > 0 else None)
            h = np.array(hs)
            lifted = bool(h.max() > LIFT_THRESHOLD_M and not r.object_table_contact)
            runs.append({"mu": mu, "lifted": lifted, "max_height_m": float(h.max()),
                         "final_height_m": float(h[-1]),
                         "max_slip_fraction": float(np.max(sfs)),
                         "slip_ratio": 1.0 / mu, "t": ts, "height_m": hs,
                         "slip_fraction": sfs, "force_ratio": frs})
    finally:
        world.close()
    return {"experiment": "same-ratio", "mass_kg": mass_kg, "weight_n": mass_kg * GRAVITY_MPS2,
            "load_per_grip": load_per_grip, "grip_to_load_ratio": 1.0 / load_per_grip,
            "grip_max_n": grip_max_n, "seed": seed, "digits": list(DIGITS), "runs": runs}


# --------------------------------------------------------------------- plots
def plot_press(results: dict[str, Any] | list[dict[str, Any]], path: str | Path) -> Path:
    """Central-line normal and shear profiles at the final increment, one line per mu."""
    plt = pyplot()
    results = [results] if isinstance(results, dict) else results
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for res in results:
        x = np.array(res["x_m"]) * 1e3
        ax[0].plot(x, np.array(res["profile_normal_n"])[-1] * 1e3, label=f"mu={res['mu']:g}")
        ax[1].plot(x, np.array(res["profile_shear_x_n"])[-1] * 1e3, marker=".",
                   label=f"mu={res['mu']:g}")
    ax[0].set(xlabel="x along central line (mm)", ylabel="taxel normal force (mN)",
              title="Normal force, final increment")
    ax[1].set(xlabel="x along central line (mm)", ylabel="taxel shear F_x (mN)",
              title="Shear along the central line (friction signature)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend()
    return save_figure(fig, path)


def plot_slip_ramp(results: dict[str, Any] | list[dict[str, Any]], path: str | Path) -> Path:
    """Slipping share of contact taxels against Q/muP, with Cattaneo-Mindlin."""
    plt = pyplot()
    results = [results] if isinstance(results, dict) else results
    fig, ax = plt.subplots(figsize=(6, 4.5))
    q = np.linspace(0, 1, 200)
    ax.plot(q, cattaneo_mindlin(q), "k-", lw=2, label="Cattaneo-Mindlin 1-(1-Q/muP)^(2/3)")
    for res in results:
        qq = [s["q_over_mu_p"] for s in res["steps"]]
        ax.plot(qq, [s["slip_fraction"] for s in res["steps"]], ".", ms=3,
                label=f"taxels, mu={res['mu']:g}, N={res['normal_n']:g} N")
    ax.set(xlabel="Q / (mu P)", ylabel="slipping share of contact", xlim=(0, 1.02),
           ylim=(0, 1.02), title="Incipient slip (MDR skin)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_same_ratio(result: dict[str, Any], path: str | Path) -> Path:
    """Object height and slipping share over time for each mu (Fig. 5.29, 5.30)."""
    plt = pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for run in result["runs"]:
        lab = f"mu={run['mu']:g} ({'lifts' if run['lifted'] else 'slides'})"
        ax[0].plot(run["t"], np.array(run["height_m"]) * 1e3, label=lab)
        ax[1].plot(run["t"], run["slip_fraction"], label=lab)
    ax[0].set(xlabel="t (s)", ylabel="object height (mm)",
              title=f"Same grip:load ratio, {result['mass_kg']:g} kg")
    ax[1].set(xlabel="t (s)", ylabel="slipping / contact taxels", ylim=(0, 1.05),
              title="Slipping share")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend()
    return save_figure(fig, path)


def plot_lift(rec, path: str | Path) -> Path:
    """The scripted lift: object height, commanded forces, slipping share and events."""
    plt = pyplot()
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    ax[0].plot(rec.t, (rec.object_z - rec.object_z[0]) * 1e3, "k")
    ax[0].set(ylabel="object height (mm)")
    ax[1].plot(rec.t, rec.grip_force_n, label="grip force (cmd)")
    ax[1].plot(rec.t, rec.load_force_n, label="load force, both digits (cmd)")
    ax[1].plot(rec.t, rec.contact_normal_n["thumb"], "--", label="thumb normal (skin)")
    ax[1].set(ylabel="force (N)")
    ax[1].legend(fontsize=8)
    for d in ("thumb", "finger"):
        ax[2].plot(rec.t, rec.slip_fraction[d], label=d)
    ax[2].set(ylabel="slipping share", xlabel="t (s)", ylim=(0, 1.05))
    ax[2].legend(fontsize=8)
    colors = {"contact": "C0", "loading": "C1", "liftoff": "C2", "hold": "C7", "slip": "C3",
              "table_contact": "C4", "release": "C5"}
    for name, t0, t1 in rec.events:
        for a in ax:
            a.axvspan(t0, max(t1, t0 + 0.005), color=colors.get(name, "C8"), alpha=0.15)
        ax[0].text(t0, ax[0].get_ylim()[1] * 0.9, name, fontsize=7, rotation=90, va="top")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("Scripted lift (events detected from the simulated state)")
    return save_figure(fig, path)
