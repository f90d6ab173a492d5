"""Afferent experiments on the simulator: the grip-lift signatures (Table 2.1).

``run_signatures`` runs the simulator's scripted lift with a slip perturbation
(contact, loading, lift-off, hold, slip, replacement, table contact, release),
encodes both digits' taxel streams with :class:`AfferentPopulation` and counts
the spikes of each class in each event window; ``plot_signatures`` draws a
raster-and-forces figure in the style of the classic grip-lift recordings
(Johansson & Westling 1984; Westling & Johansson 1987).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.afferents.model import (
    CLASS_NAMES,
    FA_I,
    FA_II,
    SA_I,
    SA_II,
    AfferentParams,
    AfferentPopulation,
)
from dexgrip_ros.cliutil import save_figure

EVENT_NAMES = ("contact", "loading", "liftoff", "hold", "slip", "table_contact", "release")
#: Counting windows start this much before the detected event: the simulator
#: detects a slip at 75 % of the contact sliding, after the mechanical transients
#: the afferents respond to (lift-off and table contact it dates exactly).
EVENT_LEAD_S = 0.02
#: Shortest counting window (s), for events detected as an instant.
MIN_WINDOW_S = 0.05
CLASSES = (FA_I, SA_I, FA_II, SA_II)


@dataclass
class SignatureRun:
    """A simulated lift with the spikes of both digits (for tests and figures)."""

    record: Any  # dexgrip_ros.sim.lift.LiftRecord
    populations: dict[str, AfferentPopulation]
    spikes: dict[str, np.ndarray]  # digit -> bool [T, n_units]
    in_contact: dict[str, np.ndarray]  # digit -> bool [n_units]: field touched in the lift
    seed: int

    @property
    def t(self) -> np.ndarray:
        return self.record.t

    def event_window(self, name: str) -> tuple[float, float] | None:
        ev = self.record.event(name)
        if ev is None:
            return None
        a, b = ev
        return (max(0.0, a - EVENT_LEAD_S), max(b, a + MIN_WINDOW_S))

    def counts(self, window: tuple[float, float], digits=None) -> dict[str, int]:
        """Spike counts per class in ``window`` (s), summed over digits."""
        m = (self.t >= window[0]) & (self.t < window[1])
        out = {CLASS_NAMES[c]: 0 for c in CLASSES}
        for d in digits or self.spikes:
            pop = self.populations[d]
            for c in CLASSES:
                out[CLASS_NAMES[c]] += int(self.spikes[d][m, pop.class_slice(c)].sum())
        return out

    def rates(self, window: tuple[float, float], digits=None) -> dict[str, float]:
        """Mean rate (imp/s per unit) per class in ``window``.

        Over units whose field was touched during the lift (FA-II: all).
        """
        m = (self.t >= window[0]) & (self.t < window[1])
        dur = max(float(m.sum()) * self.record.dt, 1e-12)
        out = {}
        for c in CLASSES:
            n_sp = n_u = 0
            for d in digits or self.spikes:
                pop = self.populations[d]
                sl = pop.class_slice(c)
                sel = self.in_contact[d][sl]
                n_sp += int(self.spikes[d][m, sl][:, sel].sum())
                n_u += int(sel.sum())
            out[CLASS_NAMES[c]] = n_sp / max(n_u, 1) / dur
        return out


def simulate_signatures(seed: int = 0, spec=None, skin=None, params: AfferentParams | None = None,
                        slip_perturbation: bool = True, record=None) -> SignatureRun:
    """Run (or reuse ``record``) the scripted lift and encode both digits."""
    if record is None:
        from dexgrip_ros.sim.lift import scripted_lift

        record = scripted_lift(spec=spec, skin=skin, slip_perturbation=slip_perturbation,
                               seed=seed)
    pops, spikes, touched = {}, {}, {}
    for i, d in enumerate(("thumb", "finger")):
        z = record.normal_n[d]
        pop = AfferentPopulation(z.shape[1], z.shape[2], pitch_m=_pitch(record), dt=record.dt,
                                 params=params, seed=2 * seed + i)
        spikes[d] = pop.process(z, record.shear_x_n[d], record.shear_y_n[d], t0=0.0).dense()
        pops[d] = pop
        contact = np.asarray(record.contact[d]).any(axis=0).ravel()  # taxels ever touched
        u = pop.units
        idx = u["row"] * pop.cols + u["col"]
        sel = contact[idx]
        sel[u["cls"] == FA_II] = True
        touched[d] = sel
    return SignatureRun(record, pops, spikes, touched, seed)


def _pitch(record) -> float:
    skin = getattr(record, "skin", None)
    return float(getattr(skin, "pitch_m", 1e-3) or 1e-3)


def run_signatures(seed: int = 0, spec=None, skin=None, params: AfferentParams | None = None,
                   plot: str | Path | None = None, run: SignatureRun | None = None
                   ) -> dict[str, Any]:
    """Spike counts per class in each event window of the scripted lift with a slip.

    Returns ``{"events": [{"event", "t_start", "t_end", "window_s", "duration_s",
    "counts": {FA_I, SA_I, FA_II, SA_II}, "rates_hz": {...}}, ...], "reference":
    {"steady_hold": ...}, "units": ..., "seed", "dt", "figure"}``; counts are
    summed over both digits, rates are per unit whose field was touched.
    """
    run = run or simulate_signatures(seed=seed, spec=spec, skin=skin, params=params)
    events = []
    for name in EVENT_NAMES:
        ev = run.record.event(name)
        if ev is None:
            continue
        win = run.event_window(name)
        events.append({"event": name, "t_start": ev[0], "t_end": ev[1], "window_s": list(win),
                       "duration_s": win[1] - win[0], "counts": run.counts(win),
                       "rates_hz": {k: round(v, 2) for k, v in run.rates(win).items()}})
    steady = steady_hold_window(run)
    result = {
        "experiment": "afferent-signatures", "seed": seed, "dt": run.record.dt,
        "events": events,
        "reference": {"steady_hold": {
            "window_s": list(steady), "duration_s": steady[1] - steady[0],
            "counts": run.counts(steady),
            "rates_hz": {k: round(v, 2) for k, v in run.rates(steady).items()}}},
        "units": {d: {CLASS_NAMES[c]: int(np.sum(p.units["cls"] == c)) for c in CLASSES}
                  for d, p in run.populations.items()},
        "sim_events": [{"name": n, "t_start": a, "t_end": b} for n, a, b in run.record.events],
    }
    if plot is not None:
        result["figure"] = str(plot_signatures(run, plot))
    return result


def steady_hold_window(run: SignatureRun) -> tuple[float, float]:
    """A quiet stretch of the hold: after the slip's aftermath, before replacement."""
    hold = run.record.event("hold")
    if hold is None:
        return (0.0, 0.0)
    a, b = hold
    slip = run.record.event("slip")
    if slip is not None and a <= slip[1] < b:
        a = slip[1] + 0.1
    return (a + 0.05, b - 0.02) if b - a > 0.1 else (a, b)


def plot_signatures(run: SignatureRun, path: str | Path, digit: str = "finger",
                    units_per_class: int = 6) -> Path:
    """Forces, object height and example spike trains per class, event lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rec = run.record
    t = rec.t
    pop, d = run.populations[digit], run.spikes[digit]
    gf = rec.normal_n[digit].sum(axis=(1, 2))
    lf = np.abs(rec.shear_x_n[digit].sum(axis=(1, 2)) + 1j * rec.shear_y_n[digit].sum(axis=(1, 2)))
    z_mm = (rec.object_z - rec.object_z[0]) * 1e3
    fig, axes = plt.subplots(7, 1, figsize=(9, 10), sharex=True,
                             gridspec_kw={"height_ratios": [1.2, 1.2, 0.8, 1.3, 1.3, 0.6, 1.0]})
    axes[0].plot(t, gf, "k", lw=1)
    axes[0].set_ylabel("grip\nforce (N)")
    axes[1].plot(t, lf, "k", lw=1)
    axes[1].set_ylabel("load\nforce (N)")
    axes[2].plot(t, z_mm, "k", lw=1)
    axes[2].set_ylabel("height\n(mm)")
    colors = {FA_I: "tab:red", SA_I: "tab:blue", FA_II: "tab:orange", SA_II: "tab:green"}
    for ax, c in zip(axes[3:], CLASSES, strict=True):
        sl = pop.class_slice(c)
        sel = np.flatnonzero(run.in_contact[digit][sl])
        counts = d[:, sl].sum(axis=0)
        win = run.event_window("contact")
        m0 = (t >= win[0]) & (t < win[1]) if win else np.zeros(t.size, bool)
        early = d[m0][:, sl].sum(axis=0)
        if sel.size:
            # half the units most active at first touch, half most active overall
            pick = list(sel[np.argsort(-early[sel], kind="stable")[:units_per_class // 2]])
            for u in sel[np.argsort(-counts[sel], kind="stable")]:
                if len(pick) >= units_per_class:
                    break
                if u not in pick:
                    pick.append(u)
            pick = np.sort(np.asarray(pick, dtype=int))
        else:
            pick = np.arange(min(units_per_class, sl.stop - sl.start))
        for row, u in enumerate(pick):
            ts = t[d[:, sl.start + u]]
            ax.vlines(ts, row + 0.1, row + 0.9, color=colors[c], lw=0.6)
        ax.set_ylim(0, max(len(pick), 1))
        ax.set_yticks([])
        ax.set_ylabel(f"{CLASS_NAMES[c].replace('_', '-')}\n({len(pick)} units)")
    for name in EVENT_NAMES:
        ev = rec.event(name)
        if ev is None:
            continue
        for ax in axes:
            ax.axvline(ev[0], color="0.6", lw=0.6, ls="--")
        axes[0].text(ev[0], axes[0].get_ylim()[1], name.replace("_", " "), rotation=45,
                     fontsize=7, va="bottom", ha="left")
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(t[0], t[-1])
    fig.suptitle(f"Simulated afferent responses during a grip-lift with a slip ({digit}, "
                 f"seed {run.seed})", y=0.995, fontsize=10)
    return save_figure(fig, path)


def run_press_responses(mus=(0.2, 0.5, 1.0), seeds=(0, 1, 2), increments: int = 100,
                        params: AfferentParams | None = None) -> dict[str, Any]:
    """FA-I responses of the thesis's press (§5.2) for several friction coefficients.

    Per (mu, seed): the FA-I spike count of the whole pad, its profile over
    the press (spikes per tenth of the increments, the thesis's 10:1
    compression) and, as the thesis's network input, the spikes per increment
    of the 10 nodes on half the central line.
    """
    from dexgrip_ros.sim.experiments import run_press

    out = []
    for mu in mus:
        for seed in seeds:
            p = run_press(mu, increments=increments, seed=seed)
            z = np.asarray(p["normal_n"])
            pop = AfferentPopulation(z.shape[1], z.shape[2], pitch_m=float(p["pitch_m"]),
                                     dt=float(p["dt"]), params=params, seed=seed)
            d = pop.process(z, np.asarray(p["shear_x_n"]), np.asarray(p["shear_y_n"])).dense()
            fa = d[:, pop.class_slice(FA_I)].reshape(len(z), z.shape[1], z.shape[2])
            r0, c0 = z.shape[1] // 2, z.shape[2] // 2
            line = fa[:, r0, c0:c0 + 10]
            tenth = max(1, len(z) // 10)
            prof = [int(fa[i:i + tenth].sum()) for i in range(0, tenth * 10, tenth)]
            out.append({"mu": mu, "seed": seed, "fa_i_total": int(fa.sum()),
                        "fa_i_profile": prof, "fa_i_line": line.astype(int).tolist()})
    return {"experiment": "afferent-press", "results": out}


#: FA-II spikes within this long after the table lets go count as signalling lift-off.
LIFTOFF_WINDOW_S = 0.02


def run_liftoff_sweep(masses=(0.1, 0.2, 0.4), materials=("silk", "plastic", "sandpaper"),
                      seed: int = 0, params: AfferentParams | None = None,
                      plot: str | Path | None = None) -> dict[str, Any]:
    """Whether FA-II signals lift-off (thesis Alg. 4), object by object.

    For every mass x material: the scripted lift (no slip perturbation), both digits
    encoded; FA-II spikes per digit in the ``LIFTOFF_WINDOW_S`` after the table lets
    go, FA-II spikes during the loading before it (false alarms), the latency of the
    first spike in that window. ``detected``: every digit fires after lift-off and
    none during loading. Materials are names from the catalogue (``config/materials.yaml``).
    """
    from dexgrip_ros.cliutil import progress
    from dexgrip_ros.control.scripted import check_grip_feasible
    from dexgrip_ros.core.materials import load_materials
    from dexgrip_ros.core.objects import ObjectSpec
    from dexgrip_ros.errors import UserError
    from dexgrip_ros.sim.lift import scripted_lift

    catalogue = load_materials()
    unknown = [m for m in materials if m not in catalogue]
    if unknown:
        raise UserError(f"liftoff: unknown material {unknown[0]!r} (known: "
                        f"{', '.join(sorted(catalogue))})")
    # every case checked (mass range, grip within the actuators) before any is simulated
    cases = [(float(m), str(name), ObjectSpec(material=catalogue[name], mass_kg=m,
                                              name=f"{name} at {m:g} kg").validate())
             for m in masses for name in materials]
    for *_, spec in cases:
        check_grip_feasible(spec)
    runs = []
    for mass, name, spec in progress(cases, total=len(cases), desc="lift-off"):
        record = scripted_lift(spec=spec, seed=seed)
        run = simulate_signatures(seed=seed, params=params, record=record)
        lift, load = record.event("liftoff"), record.event("loading")
        row: dict[str, Any] = {"mass_kg": mass, "material": name,
                               "mu_static": catalogue[name].mu_static,
                               "t_liftoff_s": None if lift is None else lift[0]}
        if lift is not None:
            t0 = lift[0]
            after = {d: run.counts((t0, t0 + LIFTOFF_WINDOW_S), digits=[d])["FA_II"]
                     for d in run.spikes}
            win = (run.t >= t0) & (run.t < t0 + LIFTOFF_WINDOW_S)
            first = [float(run.t[i]) - t0 for d in run.spikes
                     for i in np.flatnonzero(_fa_ii_spiking(run, d) & win)[:1]]
            row.update(fa_ii_after=after,
                       fa_ii_loading=run.counts((load[0], t0))["FA_II"],
                       first_spike_latency_s=min(first) if first else None)
            row["detected"] = all(v > 0 for v in after.values()) and row["fa_ii_loading"] == 0
        else:
            row.update(fa_ii_after=None, fa_ii_loading=None, first_spike_latency_s=None,
                       detected=False)
        runs.append(row)
    result = {"experiment": "liftoff", "seed": seed, "window_s": LIFTOFF_WINDOW_S,
              "runs": runs, "detected": sum(r["detected"] for r in runs), "cases": len(runs)}
    if plot is not None:
        result["figure"] = str(plot_liftoff_sweep(result, plot))
    return result


def _fa_ii_spiking(run: SignatureRun, digit: str) -> np.ndarray:
    return run.spikes[digit][:, run.populations[digit].class_slice(FA_II)].any(axis=1)


def plot_liftoff_sweep(result: dict[str, Any], path: str | Path) -> Path:
    """Bars per object: FA-II spikes after lift-off (per digit) and during loading."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = result["runs"]
    labels = [f"{r['material']}\n{r['mass_kg']:g} kg" for r in runs]
    x = np.arange(len(runs))
    after = [[(r["fa_ii_after"] or {}).get(d, 0) for r in runs] for d in ("thumb", "finger")]
    ms = f"{result['window_s'] * 1e3:g} ms"
    loading = [r["fa_ii_loading"] or 0 for r in runs]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(runs) + 2), 3.6))
    w = 0.27
    ax.bar(x - w, after[0], w, label=f"thumb, {ms} after lift-off", color="C1")
    ax.bar(x, after[1], w, label=f"finger, {ms} after lift-off", color="C3")
    ax.bar(x + w, loading, w, label="both, during loading (false alarms)", color="C7")
    ax.set_yscale("symlog", linthresh=10)   # a few spikes at lift-off, false alarms by 100
    top = max([*after[0], *after[1], *loading, 1])
    for i, r in enumerate(runs):
        ax.text(i, 1.6 * top, "detected" if r["detected"] else "missed",
                ha="center", va="bottom", fontsize=8,
                color="green" if r["detected"] else "red")
    ax.set_ylim(0, 4 * top)
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("FA-II spikes (symlog)")
    ax.set_title(f"FA-II at lift-off, scripted lift (seed {result['seed']}): "
                 f"{result['detected']} of {result['cases']} detected")
    ax.legend(fontsize=7, loc="upper left", ncols=3)
    return save_figure(fig, path, dpi=120)
