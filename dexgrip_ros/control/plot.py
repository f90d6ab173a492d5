"""Figures of closed-loop lifts (matplotlib, PNG): one lift, and a suite's summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.core.constants import DIGITS


def plot_lift(result, spec, path: Path) -> None:
    """Forces per digit, height, phases, slip estimate vs truth, spike rasters of one lift."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dexgrip_ros.core.sensing import CLASS_NAMES
    from dexgrip_ros.msgconv import from_field, spikes_from_msg

    tr = result.trace
    if tr is None or len(tr) == 0:
        from dexgrip_ros.errors import UserError

        raise UserError("--plot: the lift ran no tick, nothing to draw")
    s = result.streams
    fig, ax = plt.subplots(6, 1, figsize=(9, 12), sharex=True,
                           gridspec_kw={"height_ratios": [1.2, 1.0, 0.8, 1.0, 1.3, 1.3]})
    t = tr.t
    ax[0].plot(t, tr.grip_force_n, "k", lw=1.2, label="grip commanded")
    for j, d in enumerate(DIGITS):
        ax[0].plot(t, tr.contact_normal_n[:, j], lw=1, label=f"{d} normal (true)")
        ax[1].plot(t, tr.load_force_n[:, j], lw=1, ls="--", label=f"{d} load commanded")
        ax[1].plot(t, np.hypot(*tr.contact_tangential_n[:, j].T), lw=1,
                   label=f"{d} tangential (true)")
    ax[0].set_ylabel("grip (N)")
    ax[1].axhline(tr.mass_kg * 9.81 / 2, color="0.6", ls=":", lw=1, label="half the weight")
    ax[1].set_ylabel("load (N)")
    ax[2].plot(t, (tr.object_z_m - tr.object_z_m[0]) * 1e3, "k", lw=1)
    ax[2].set_ylabel("height (mm)")
    for j, d in enumerate(DIGITS):
        ax[3].plot(t, tr.true_slip_share[:, j], lw=1, label=f"{d} true")
        ax[3].plot(t, tr.slip_share[:, j], lw=1, ls="--", label=f"{d} estimate")
    ax[3].set_ylabel("slipping share")
    colors = ["tab:red", "tab:blue", "tab:orange", "tab:green"]
    for a, d in zip(ax[4:], DIGITS, strict=True):
        msgs = s.get(f"spikes/{d}") or []
        if not msgs:
            a.text(0.5, 0.5, "spikes not collected", transform=a.transAxes, ha="center")
            continue
        _, units, _ = spikes_from_msg(msgs[0])
        classes = units.unit_class
        order = np.argsort(classes, kind="stable")
        row_of = np.empty_like(order)
        row_of[order] = np.arange(order.size)
        xs, ys, cs = [], [], []
        for k, m in enumerate(msgs[:len(t)]):
            u = from_field(m.spike_unit, np.uint32)
            b = from_field(m.spike_bin, np.uint32)
            xs.append(t[k] - tr.tick_s + (b + 1) * m.bin_width_s)
            ys.append(row_of[u])
            cs.append(classes[u])
        if xs:
            x, y, c = np.concatenate(xs), np.concatenate(ys), np.concatenate(cs)
            a.scatter(x, y, s=1.5, c=[colors[i] for i in c], marker="|")
        for code, name in CLASS_NAMES.items():
            rows = row_of[classes == code]
            if rows.size:
                a.text(t[-1], rows.mean(), f" {name}", color=colors[code], va="center",
                       fontsize=8)
        a.set_ylabel(f"{d} units")
    for span in tr.phase_spans():
        for a in ax:
            a.axvline(span["t_start"], color="0.85", lw=0.8, zorder=0)
        ax[2].text(span["t_start"], ax[2].get_ylim()[1] * 0.9, span["name"], fontsize=7,
                   rotation=90, va="top")
    ax[-1].set_xlabel("sim time (s)")
    for a in (ax[0], ax[1], ax[3]):
        a.legend(fontsize=7, loc="upper left")
    for a in ax:
        a.grid(alpha=0.3)
    ctl = (tr.report or {}).get("outcome", "")
    fig.suptitle(f"Closed-loop lift through the ROS graph: {spec.name} "
                 f"({spec.material.name}, mu {spec.face_materials['thumb'].mu_static:.2f}/"
                 f"{spec.face_materials['finger'].mu_static:.2f}, {spec.mass * 1e3:.0f} g): "
                 f"{ctl}", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_suite(out: dict[str, Any], path: Path) -> None:
    """Per controller: hold safety margin and peak grip per object, drops marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = out["results"]
    objects = list(dict.fromkeys(r["object"] for r in results))
    fig, ax = plt.subplots(2, 1, figsize=(max(8, 0.25 * len(objects) + 4), 7), sharex=True)
    x = np.arange(len(objects))
    for i, ctl in enumerate(out["controllers"]):
        rs = {r["object"]: r for r in results if r["controller"] == ctl}
        m = [rs.get(o, {}).get("hold_safety_margin") for o in objects]
        g = [rs.get(o, {}).get("peak_grip_force_n") for o in objects]
        dx = (i - len(out["controllers"]) / 2) * 0.15
        ax[0].scatter(x + dx, [np.nan if v is None else v for v in m], s=12, label=ctl)
        ax[1].scatter(x + dx, [np.nan if v is None else v for v in g], s=12, label=ctl)
        drops = [j for j, o in enumerate(objects) if rs.get(o, {}).get("dropped")]
        ax[1].scatter(x[drops] + dx, np.zeros(len(drops)), marker="x", color="k", s=20)
    ax[0].axhspan(0.1, 0.4, color="tab:green", alpha=0.1, label="human band")
    ax[0].set_yscale("symlog", linthresh=1.0)
    ax[0].set_ylabel("hold safety margin")
    ax[1].set_ylabel("peak grip (N); x = drop")
    ax[1].set_xticks(x)
    ax[1].set_xticklabels(objects, rotation=90, fontsize=7)
    for a in ax:
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    fig.suptitle(f"suite {out['suite']}", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
