"""``dexgrip plot``: the grip-lift figure of Johansson & Westling from any recorded lift.

Panels, on the bag's sim-time axis (header stamps): grip force (normal taxel
sum) and load force (tangential taxel sum) per digit, the grip:load ratio,
the object's height, spike rasters of the four afferent classes, and optionally
taxel heat maps (normal force per taxel) of each digit at chosen instants. The
streams are found by type, not by name: every ``TaxelArray`` and
``AfferentSpikes`` topic (the digit from the message), and the object's pose
from the simulator's ``ObjectGroundTruth`` (or, for bags of other graphs, a
``PoseStamped`` topic with "object" in its name); the controller's phases, as bands
behind every panel, from its ``GraspState`` (a closed-loop lift). Messages
are decoded from the bag's own schemas, so any bag of the graph plots
without our packages installed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.bags.reader import open_bag
from dexgrip_ros.errors import UserError
from dexgrip_ros.msgconv import from_field

TAXEL_TYPE = "dexgrip_interfaces/msg/TaxelArray"
SPIKE_TYPE = "dexgrip_interfaces/msg/AfferentSpikes"
OBJECT_TRUTH_TYPE = "dexgrip_interfaces/msg/ObjectGroundTruth"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
GRASP_STATE_TYPE = "dexgrip_interfaces/msg/GraspState"
CLASS_NAMES = ("FA-I", "SA-I", "FA-II", "SA-II")   # AfferentSpikes.FA_I .. SA_II
CLASS_COLORS = ("tab:red", "tab:blue", "tab:orange", "tab:green")
LOAD_FLOOR_N = 0.05  # the ratio is drawn only where the load exceeds this


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def lift_series(bag_path: str | Path) -> dict[str, Any]:
    """Per digit: force time series from the taxels and spike events; the object height."""
    with open_bag(bag_path) as bag:
        types = bag.topics
        taxel_topics = [t for t, ty in types.items() if ty == TAXEL_TYPE]
        spike_topics = [t for t, ty in types.items() if ty == SPIKE_TYPE]
        poses = [t for t, ty in types.items() if ty == POSE_TYPE]
        pose_topics = ([t for t, ty in types.items() if ty == OBJECT_TRUTH_TYPE]
                       or [t for t in poses if "object" in t] or poses[:1])
        state_topics = [t for t, ty in types.items() if ty == GRASP_STATE_TYPE][:1]
        if not taxel_topics:
            raise UserError(f"'{bag_path}' has no {TAXEL_TYPE} topic to plot")
        states: list[tuple[float, str]] = []
        forces: dict[str, dict[str, list]] = {}
        spikes: dict[str, dict[str, list]] = {}
        height: list[tuple[float, float]] = []
        for topic, _log, msg in bag.decoded(taxel_topics + spike_topics + pose_topics
                                            + state_topics):
            if topic in state_topics:
                states.append((_stamp(msg), str(msg.phase)))
            elif topic in pose_topics:
                height.append((_stamp(msg), msg.pose.position.z))
            elif topic in taxel_topics:
                n, size = int(msg.num_samples), int(msg.rows) * int(msg.cols)
                f = forces.setdefault(msg.digit or topic, {"t": [], "grip": [], "load": [],
                                                           "normal": []})
                normal = from_field(msg.normal_n, np.float64).reshape(n, size)
                sx = from_field(msg.shear_x_n, np.float64).reshape(n, size).sum(1)
                sy = from_field(msg.shear_y_n, np.float64).reshape(n, size).sum(1)
                f["t"].append(_stamp(msg) + np.arange(n) * msg.sample_period_s)
                f["grip"].append(normal.sum(1))
                f["load"].append(np.hypot(sx, sy))
                f["normal"].append(normal.reshape(n, int(msg.rows), int(msg.cols)))
            else:
                s = spikes.setdefault(msg.digit or topic, {"t": [], "unit": [], "cls": None})
                s["cls"] = from_field(msg.unit_class, np.uint8)  # uint8[] decodes as bytes
                bins = from_field(msg.spike_bin, np.float64)
                s["t"].append(_stamp(msg) + bins * msg.bin_width_s)
                s["unit"].append(from_field(msg.spike_unit, np.int64))
    for f in forces.values():
        for key in ("t", "grip", "load", "normal"):
            f[key] = np.concatenate(f[key])
    for s in spikes.values():
        s["t"] = np.concatenate(s["t"]) if s["t"] else np.zeros(0)
        s["unit"] = np.concatenate(s["unit"]) if s["unit"] else np.zeros(0, np.int64)
    h = np.asarray(height, np.float64).reshape(-1, 2)
    return {"forces": forces, "spikes": spikes, "height_t": h[:, 0], "height_m": h[:, 1],
            "phases": phase_spans(sorted(states))}


def phase_spans(states: list[tuple[float, str]]) -> list[tuple[str, float, float]]:
    """(phase, start, end) runs of the controller's GraspState phases (sim time, s)."""
    out: list[tuple[str, float, float]] = []
    for t, phase in states:
        if out and out[-1][0] == phase:
            out[-1] = (phase, out[-1][1], t)
        else:
            if out:
                out[-1] = (out[-1][0], out[-1][1], t)
            out.append((phase, t, t))
    return out


def frame_at(series: dict[str, Any], digit: str, t_s: float) -> np.ndarray:
    """The normal force per taxel [rows, cols] of ``digit`` nearest ``t_s`` (s from the start)."""
    f = series["forces"][digit]
    t0 = min(float(g["t"][0]) for g in series["forces"].values())
    return f["normal"][int(np.argmin(np.abs(f["t"] - t0 - t_s)))]


def draw(series: dict[str, Any], out: Path, at_s: list[float] = ()) -> None:
    """The figure: forces, ratio, height, rasters; taxel heat maps at ``at_s``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    forces, spikes = series["forces"], series["spikes"]
    t0 = min(float(f["t"][0]) for f in forces.values())
    raster_digit = "finger" if "finger" in spikes else next(iter(spikes), None)
    fig = plt.figure(figsize=(9, 11 + 2.2 * bool(at_s)), layout="constrained")
    top, bottom = (fig.subfigures(2, 1, height_ratios=[11, 2.2]) if at_s else (fig, None))
    ax = top.subplots(4 + (raster_digit is not None), 1, sharex=True,
                      gridspec_kw={"height_ratios": [1.2, 1.2, 0.8, 0.8]
                                   + ([2.0] if raster_digit is not None else [])})
    for digit, f in sorted(forces.items()):
        t = f["t"] - t0
        ax[0].plot(t, f["grip"], lw=1, label=f"{digit}")
        ax[1].plot(t, f["load"], lw=1, label=f"{digit}")
        ratio = np.where(f["load"] > LOAD_FLOOR_N, f["grip"] / np.maximum(f["load"], 1e-9),
                         np.nan)
        ax[2].plot(t, ratio, lw=1, label=digit)
    ax[0].set_ylabel("grip force (N)\n(normal taxel sum)")
    ax[1].set_ylabel("load force (N)\n(tangential taxel sum)")
    ax[2].set_ylabel("grip:load")
    ax[2].set_ylim(0, None)
    for a in ax[:3]:
        a.legend(loc="upper right", fontsize=8)
    if series["height_t"].size:
        z = series["height_m"]
        ax[3].plot(series["height_t"] - t0, (z - z[0]) * 1e3, "k", lw=1)
    ax[3].set_ylabel("object height (mm)")
    if raster_digit is not None:
        s = spikes[raster_digit]
        cls = s["cls"]
        order = np.argsort(cls, kind="stable")
        row = np.empty_like(order)
        row[order] = np.arange(order.size)
        for code, (name, color) in enumerate(zip(CLASS_NAMES, CLASS_COLORS, strict=True)):
            sel = cls[s["unit"]] == code
            ax[4].scatter(s["t"][sel] - t0, row[s["unit"][sel]], s=1.5, color=color,
                          label=f"{name} ({int((cls == code).sum())} units)")
        ax[4].set_ylabel(f"{raster_digit} afferent units")
        ax[4].legend(loc="upper right", fontsize=8, markerscale=5)
    ax[-1].set_xlabel("time (s)")
    palette = plt.get_cmap("tab10")
    for i, (phase, a0, a1) in enumerate(series.get("phases", [])):
        for a in ax[:4]:
            a.axvspan(a0 - t0, a1 - t0, color=palette(i % 10), alpha=0.08, lw=0)
        ax[3].text((a0 + a1) / 2 - t0, 1.0, phase, transform=ax[3].get_xaxis_transform(),
                   ha="center", va="bottom", fontsize=6, rotation=90)
    for t in at_s:
        ax[0].axvline(t, color="0.5", lw=0.8, ls=":")
    if bottom is not None:
        digits = sorted(forces)
        maps = bottom.subplots(1, len(at_s) * len(digits), squeeze=False)[0]
        vmax = max(float(frame_at(series, d, t).max()) for d in digits for t in at_s) or 1.0
        for i, (t, d) in enumerate((t, d) for t in at_s for d in digits):
            image = maps[i].imshow(frame_at(series, d, t), vmin=0.0, vmax=vmax, cmap="viridis",
                                   aspect="auto")
            maps[i].set_title(f"{d} {t:g} s", fontsize=8)
            maps[i].set_xticks([])
            maps[i].set_yticks([])
        bottom.colorbar(image, ax=list(maps), label="taxel normal force (N)")
    top.suptitle("grip-lift (Johansson & Westling)")
    try:
        fig.savefig(out, dpi=110)
    except OSError as exc:
        raise UserError(f"cannot write '{out}': {exc.strerror or exc}") from None
    finally:
        plt.close(fig)


def plot_bag(bag_path: str | Path, out: str | Path, at_s: list[float] = ()) -> dict[str, Any]:
    """Draw the grip-lift figure of a bag to the PNG ``out``; returns what it showed.

    ``at_s``: times (s from the first taxel sample) of taxel heat maps to add.
    """
    out = Path(out)
    if out.suffix.lower() != ".png":
        raise UserError(f"-o expects a .png path, got '{out}'")
    series = lift_series(bag_path)
    span = max(float(f["t"][-1]) for f in series["forces"].values()) - min(
        float(f["t"][0]) for f in series["forces"].values())
    for t in at_s:
        if not 0.0 <= t <= span:
            raise UserError(f"--at {t:g} s is outside the recorded 0 .. {span:.3f} s")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot write '{out}': {exc.strerror or exc}") from None
    draw(series, out, list(at_s))
    forces = series["forces"]
    t = np.concatenate([f["t"] for f in forces.values()])
    z = series["height_m"]
    return {"output": str(out), "digits": sorted(forces),
            "duration_s": float(t.max() - t.min()),
            "peak_grip_n": {d: float(f["grip"].max()) for d, f in forces.items()},
            "peak_load_n": {d: float(f["load"].max()) for d, f in forces.items()},
            "lift_height_m": float(z.max() - z[0]) if z.size else None,
            "spikes": {d: int(s["unit"].size) for d, s in series["spikes"].items()},
            "phases": [{"name": n, "t_start": a, "t_end": b} for n, a, b in series["phases"]]}
