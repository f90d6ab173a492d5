"""``dexgrip soak``: the lockstep graph lifting random objects back to back, watched.

The graph (lockstep sim_node, afferent_node, memory_node; composed in this process
or one process per node, :func:`dexgrip_ros.graph.bench.lockstep_session`) lifts
one random object after another (:func:`random_object`: catalogue material, mass,
size and a grip-face taper varied) for ``duration_s``. Recorded:

* per node, every ``sample_s``: resident memory (``VmRSS``) and CPU share
  (user + system time over wall time) from ``/proc``; composed, the one process
  is the graph (``graph``), and the lockstep client's own process is ``client``
  when the nodes run apart;
* per lift: ticks, tick latency median / p99 / max (the client's wall time from
  a tick's command to its last message), the object's lift height (ground truth:
  this process scores), success (lifted at least ``LIFTED_MM``);
* hangs: a tick not complete within ``hang_s``: timed out (the client's
  :class:`~dexgrip_ros.lockstep.LockstepTimeout`; the tick is waited for once
  more, then the lift is given up and the next one starts with a scene reset) or
  complete but late;
* errors: a failed scene reset, a lift given up, a node process that exited
  (which ends the soak).

Two drivers. The lockstep client's (:data:`LiftDriver`, a function stepping the
ticks itself: the scripted open-loop lift :func:`scripted_driver` by default, any
other by ``driver=``), or ``driver="closed-loop"``: the whole lift graph
(:class:`~dexgrip_ros.liftgraph.LiftGraph`: memory, sim in lockstep, afferent,
estimator and controller nodes) and one ``Lift`` goal per object, the phase
controller closing the loop through controller_node. Closed loop, a tick's latency is
the wall time between two of the controller's GraspStates (the whole loop: sim,
afferent, estimator, controller), a hang is a goal the controller aborted on a stall
(its ``stall_timeout_s`` is ``hang_s``), and each lift's outcome (released, dropped,
not lifted, aborted) and the scorer's drop are recorded.
"""

from __future__ import annotations

import array
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dexgrip_ros.errors import UserError

#: A lift counts as lifted when the object rose at least this much (mm, ground truth).
LIFTED_MM = 10.0
#: Default wall-time bound of one tick (s) beyond which it counts as a hang.
HANG_S = 10.0


@dataclass
class LiftContext:
    """What a lift driver gets: the lockstep client, the tick bound, and ``step``.

    ``step(command)`` runs one tick through :meth:`LockstepClient.step` with the soak's
    hang bound. A tick over the bound is a hang: one that timed out (``kind``
    "timeout"; the tick is waited for once more before the error goes up and the lift
    is given up) or one that completed late ("late"; composed, the graph's callbacks
    run inside the wait, so a slow tick completes instead of timing out).
    ``samples_per_tick`` and ``dt`` give the tick's simulated time.
    """

    client: object
    samples_per_tick: int
    dt: float
    hang_s: float
    hangs: list = field(default_factory=list)
    lift: int = 0

    def step(self, command) -> dict:
        from dexgrip_ros.lockstep import LockstepTimeout

        k = self.client.tick
        try:
            out = self.client.step(command, timeout=self.hang_s)
        except LockstepTimeout as exc:
            self.hangs.append({"lift": self.lift, "tick": k, "kind": "timeout",
                               "error": str(exc)})
            return self.client.step(command, timeout=self.hang_s)   # a late tick returns now
        took = self.client.tick_s[-1]
        if took > self.hang_s:     # complete, but late (composed: the wait cannot time out
            self.hangs.append({"lift": self.lift, "tick": k, "kind": "late",   # mid-callback)
                               "error": f"tick {k} took {took:.3f} s (bound {self.hang_s:g} s)"})
        return out


#: ``driver(ctx, spec) -> dict``: run one whole lift of ``spec`` through ``ctx.step``
#: (the scene is already reset to ``spec``); returns extra per-lift figures (may be {}).
LiftDriver = Callable[[LiftContext, object], dict]


def scripted_driver(ctx: LiftContext, spec) -> dict:
    """The open-loop scripted lift (``control/scripted.py``), tick by tick."""
    from dexgrip_ros.control.scripted import T_END, lift_command

    tick_s = ctx.samples_per_tick * ctx.dt
    for k in range(int(round(T_END / tick_s))):
        ctx.step(lift_command(k * tick_s, spec))
    return {}


def random_object(rng: np.random.Generator, materials) -> object:
    """A random object the scripted lift can grip: material, mass, size, taper.

    Sizes within the hand's reach (grip width 30-60 mm), masses 50-400 g (drawn
    again while the script's peak grip force would exceed the actuators), a taper
    of up to 5 degrees on a third of the objects.
    """
    from dexgrip_ros.control.scripted import check_grip_feasible
    from dexgrip_ros.core.objects import ObjectSpec

    names = sorted(materials)
    for _ in range(100):
        name = names[int(rng.integers(len(names)))]
        d = {"material": name, "mass_kg": float(rng.uniform(0.05, 0.4)),
             "size_m": [float(rng.uniform(0.04, 0.07)), float(rng.uniform(0.03, 0.06)),
                        float(rng.uniform(0.06, 0.1))],
             "surface_angle_deg": float(rng.uniform(-5.0, 5.0)) if rng.random() < 1 / 3
             else 0.0,
             "visual_id": f"{name}_soak"}
        try:
            spec = ObjectSpec.from_dict(d, materials)
            check_grip_feasible(spec)
        except UserError:
            continue
        return spec
    raise UserError("soak: no grippable random object in 100 draws")


def object_sequence(seed: int, materials):
    """The soak's lifts in order: ``(spec, lift seed)`` for lift 0, 1, 2, ... (endless).

    One generator seeded with ``seed`` draws the first object, then per lift its seed,
    then the next object: :func:`run_soak`'s sequence, and the in-process replay of it
    (``control/soakdrop.py``).
    """
    rng = np.random.default_rng(seed)
    spec = random_object(rng, materials)
    while True:
        yield spec, int(rng.integers(2**31 - 1))
        spec = random_object(rng, materials)


# -- /proc sampling ------------------------------------------------------------------

def proc_sample(pid: int) -> tuple[float, float] | None:
    """(RSS in MB, CPU seconds user + system) of ``pid``, or None if it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            rss = next((int(line.split()[1]) / 1024.0 for line in f
                        if line.startswith("VmRSS:")), float("nan"))
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, StopIteration):
        return None
    return rss, (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Sampler:
    """A thread sampling RSS and CPU of named processes every ``period_s``."""

    def __init__(self, pids: dict[str, int], period_s: float) -> None:
        self.pids, self.period_s = pids, period_s
        self.samples: list[dict] = []     # {"t": s since start, name: [rss MB, cpu %]}
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._last = {n: (self._t0, (proc_sample(p) or (math.nan, 0.0))[1])
                      for n, p in pids.items()}
        self._thread = threading.Thread(target=self._run, name="soak-sampler", daemon=True)

    def start(self) -> None:
        self.sample()
        self._thread.start()

    def sample(self) -> None:
        now = time.monotonic()
        row: dict = {"t": now - self._t0}
        for name, pid in self.pids.items():
            got = proc_sample(pid)
            if got is None:
                continue
            rss, cpu = got
            t_last, cpu_last = self._last[name]
            share = 100.0 * (cpu - cpu_last) / (now - t_last) if now > t_last else math.nan
            self._last[name] = (now, cpu)
            row[name] = [rss, share]
        self.samples.append(row)

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            self.sample()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()
        self.sample()


def node_summary(samples: list[dict], name: str, warm_s: float) -> dict:
    """RSS at the first sample after ``warm_s`` and at the end, its growth, CPU shares."""
    rows = [(r["t"], *r[name]) for r in samples if name in r]
    if not rows:
        return {}
    t, rss, cpu = (np.array(c, float) for c in zip(*rows, strict=True))
    base = int(np.searchsorted(t, warm_s)) if t[-1] > warm_s else 0
    base = min(base, len(t) - 1)
    cpu = cpu[1:] if len(cpu) > 1 else cpu      # the first share has no interval
    return {"rss_mb_first": float(rss[0]), "rss_mb_warm": float(rss[base]),
            "rss_mb_end": float(rss[-1]), "rss_mb_max": float(rss.max()),
            "rss_growth_mb": float(rss[-1] - rss[base]),
            "rss_growth_pct": float(100.0 * (rss[-1] - rss[base]) / rss[base]),
            "cpu_pct_mean": float(np.nanmean(cpu)) if cpu.size else math.nan,
            "cpu_pct_max": float(np.nanmax(cpu)) if cpu.size else math.nan}


# -- the soak ------------------------------------------------------------------------

#: ``driver`` of :func:`run_soak` for the Lift action through controller_node.
CLOSED_LOOP = "closed-loop"
#: The soak's drivers by their CLI name (``dexgrip soak --driver``).
DRIVERS = ("scripted", CLOSED_LOOP)


class _LockstepSoak:
    """The lockstep graph and client; one lift = a scene reset and ``driver``'s ticks."""

    def __init__(self, client, driver: LiftDriver, hang_s: float) -> None:
        self.client, self.driver, self.hang_s = client, driver, hang_s
        procs = client.processes
        self.procs = procs
        self.pids = ({c.name: c.proc.pid for c in procs.children} | {"client": os.getpid()}
                     if procs is not None else {"graph": os.getpid()})
        self.ctx = LiftContext(client, 0, 0.0, hang_s)
        self.hangs = self.ctx.hangs

    def start(self, first, seed: int, materials, timeout: float) -> None:
        from dexgrip_interfaces.srv import ResetScene

        from dexgrip_ros.graph.bench import DT_S, SAMPLES_PER_TICK
        from dexgrip_ros.msgconv import spec_to_msg

        self.ctx.samples_per_tick, self.ctx.dt = SAMPLES_PER_TICK, DT_S
        res = self.client.reset_scene(ResetScene.Request(seed=seed, spec=spec_to_msg(
            first, materials)), timeout=timeout)
        if not res.success:
            raise UserError(f"soak: the first scene reset failed: {res.message}")
        self.client.wait_ready(timeout)

    def lift(self, i: int, spec, seed: int, materials, record: dict) -> list[float]:
        """Run lift ``i`` into ``record``; the ticks' latencies (s)."""
        from dexgrip_interfaces.srv import ResetScene

        from dexgrip_ros.lockstep import OBJECT_TRUTH_STREAM
        from dexgrip_ros.msgconv import spec_to_msg

        self.ctx.lift = i
        try:
            res = self.client.reset_scene(ResetScene.Request(seed=seed, spec=spec_to_msg(
                spec, materials)), timeout=max(self.hang_s, 30.0))
            if not res.success:
                raise UserError(f"reset_scene failed: {res.message}")
            record.update(self.driver(self.ctx, spec) or {})
            record["error"] = None
        except UserError as exc:
            record["error"] = str(exc)
        z = [m.pose.position.z for m in self.client.received.get(OBJECT_TRUTH_STREAM, [])]
        height = (max(z) - z[0]) * 1e3 if z else math.nan
        record.update({"lift_height_mm": height, "lifted": bool(height >= LIFTED_MM)})
        return list(self.client.tick_s)

    def name(self) -> str:
        return getattr(self.driver, "__name__", str(self.driver))


class _ClosedLoopSoak:
    """The lift graph; one lift = a ``Lift`` goal of the phase controller."""

    def __init__(self, graph, hang_s: float) -> None:
        self.graph, self.hang_s = graph, hang_s
        self.procs = graph.procs
        self.pids = ({c.name: c.proc.pid for c in graph.procs.children}
                     | {"client": os.getpid()} if graph.procs is not None
                     else {"graph": os.getpid()})
        self.hangs: list[dict] = []

    def start(self, first, seed: int, materials, timeout: float) -> None:
        pass                          # LiftGraph is up and matched when it exists

    def lift(self, i: int, spec, seed: int, materials, record: dict) -> list[float]:
        from dexgrip_ros.control.api import LiftGoal

        g = self.graph
        try:
            res = g.lift(spec, "phase", LiftGoal(), seed=seed,
                         timeout=max(600.0, 50 * self.hang_s))
        except UserError as exc:
            record["error"] = str(exc)
            res = None
        objs = g.col.by_tick.get("object_truth", {})
        z = [objs[k].pose.position.z for k in sorted(objs)]
        height = (max(z) - z[0]) * 1e3 if z else math.nan
        record.update({"lift_height_mm": height, "lifted": bool(height >= LIFTED_MM)})
        arrival = g.col.arrival.get("state", {})
        stamps = [arrival[k] for k in sorted(arrival)]
        tick_s = list(np.diff(stamps)) if len(stamps) > 1 else []
        if res is None:
            return tick_s
        r = res.report
        record.update({"error": None, "outcome": r.outcome, "reason": r.reason,
                       "success": bool(r.success),
                       "dropped": bool(res.score.get("dropped", False)) if res.score
                       else r.outcome == "dropped"})
        if r.outcome == "aborted" and "stalled" in r.reason:
            self.hangs.append({"lift": i, "tick": int(r.metrics.get("ticks", 0)) - 1,
                               "kind": "stall", "error": r.reason})
        return tick_s

    def name(self) -> str:
        return CLOSED_LOOP


def _session(driver, mode: str, seed: int, hang_s: float):
    """The graph of ``driver`` (a context manager yielding its soak session)."""
    from contextlib import contextmanager

    @contextmanager
    def lockstep():
        from dexgrip_ros.graph.bench import lockstep_session

        with lockstep_session(mode, seed) as client:
            yield _LockstepSoak(client, driver, hang_s)

    @contextmanager
    def closed_loop():
        from dexgrip_ros.liftgraph import GraphOptions, LiftGraph

        graph = LiftGraph(GraphOptions(processes=mode == "processes", seed=seed, timing=True,
                                       stall_timeout_s=hang_s, controller="phase"))
        try:
            yield _ClosedLoopSoak(graph, hang_s)
        finally:
            graph.close()

    return closed_loop() if driver == CLOSED_LOOP else lockstep()


def run_soak(duration_s: float, mode: str = "processes", seed: int = 0,
             hang_s: float = HANG_S, sample_s: float = 10.0, warm_s: float | None = None,
             driver: LiftDriver | str = scripted_driver, max_lifts: int | None = None,
             startup_timeout_s: float = 120.0, log=None) -> dict:
    """Lift random objects back to back for ``duration_s`` (or ``max_lifts``); figures.

    ``driver``: a :data:`LiftDriver` on the lockstep graph (default the scripted lift),
    or :data:`CLOSED_LOOP` (``"closed-loop"``): the lift graph and the Lift action.
    ``warm_s``: RSS growth is measured from the first sample after it (default: a
    tenth of the duration, at most 60 s: imports, numba's cache and DDS pools first).
    ``log(line)`` gets one line per lift (default: nothing). Start-up (processes up,
    the first scene reset, peers matched; bounded by ``startup_timeout_s``) comes before
    the clock of ``duration_s`` and the sampling start; a graph that does not come up
    is a UserError.
    """
    from collections import Counter

    from dexgrip_ros.core.materials import load_materials
    from dexgrip_ros.lockstep import tick_summary
    from dexgrip_ros.nodeutil import freeze_startup_objects

    if not (duration_s > 0 and math.isfinite(duration_s)):
        raise UserError(f"soak: duration must be a positive number of seconds, got {duration_s}")
    if isinstance(driver, str) and driver not in (CLOSED_LOOP, "scripted"):
        raise UserError(f"soak: driver must be one of {', '.join(DRIVERS)}, got {driver!r}")
    if driver == "scripted":
        driver = scripted_driver
    warm_s = min(60.0, duration_s / 10) if warm_s is None else warm_s
    materials = load_materials()
    sequence = object_sequence(seed, materials)
    load0 = os.getloadavg()
    lifts: list[dict] = []
    errors: list[dict] = []
    all_ticks = array.array("d")    # 8 bytes a tick: the soak's own memory stays small
    t_start = time.monotonic()
    with _session(driver, mode, seed, hang_s) as soak:
        procs = soak.procs
        pids = soak.pids
        # start-up apart (its bound is not a tick's): the first object, peers matched
        first, first_seed = next(sequence)
        soak.start(first, seed, materials, startup_timeout_s)
        startup_s = time.monotonic() - t_start
        freeze_startup_objects()
        t_start = time.monotonic()
        sampler = Sampler(pids, sample_s)
        sampler.start()
        try:
            while time.monotonic() - t_start < duration_s and (max_lifts is None
                                                               or len(lifts) < max_lifts):
                i = len(lifts)
                spec, lift_seed = (first, first_seed) if i == 0 else next(sequence)
                t_lift = time.monotonic() - t_start
                record = {"lift": i, "t_s": t_lift, "material": spec.material.name,
                          "mass_kg": spec.mass, "size_m": list(spec.size_m),
                          "surface_angle_deg": spec.surface_angle_deg}
                hangs_before = len(soak.hangs)
                tick_s = soak.lift(i, spec, lift_seed, materials, record)
                if record["error"]:
                    errors.append({"lift": i, "t_s": time.monotonic() - t_start,
                                   "error": record["error"]})
                if procs is not None:
                    try:
                        procs.check_alive()
                    except UserError as exc:
                        if not record["error"]:
                            errors.append({"lift": i, "t_s": time.monotonic() - t_start,
                                           "error": str(exc)})
                        record["error"] = record["error"] or str(exc)
                        lifts.append(record)
                        break
                ticks = tick_summary(tick_s)
                all_ticks.extend(tick_s)
                record.update({"ticks": ticks["ticks"], "tick_ms_median": ticks["median"],
                               "tick_ms_p99": ticks["p99"], "tick_ms_max": ticks["max"],
                               "hangs": len(soak.hangs) - hangs_before,
                               "wall_s": time.monotonic() - t_start - t_lift})
                lifts.append(record)
                if log is not None:
                    log(f"lift {i}: {record['material']} {record['mass_kg'] * 1e3:.0f} g, "
                        f"{record['ticks']} ticks, median {record['tick_ms_median']:.2f} ms, "
                        f"p99 {record['tick_ms_p99']:.2f} ms, height "
                        f"{record['lift_height_mm']:.1f} mm"
                        + (f", {record['outcome']}" if "outcome" in record else "")
                        + (f", error: {record['error']}" if record["error"] else ""))
        finally:
            sampler.stop()
    elapsed = time.monotonic() - t_start
    ticks = tick_summary(all_ticks)
    nodes = {name: node_summary(sampler.samples, name, warm_s) for name in pids}
    out = {"mode": mode, "seed": seed, "duration_s": duration_s, "elapsed_s": elapsed,
           "startup_s": startup_s, "hang_s": hang_s, "sample_s": sample_s, "warm_s": warm_s,
           "driver": soak.name(),
           "load_average": {"start": list(load0), "end": list(os.getloadavg())},
           "cpus": os.cpu_count(),
           "lifts": len(lifts), "lifted": sum(r.get("lifted", False) for r in lifts),
           "ticks": ticks["ticks"], "tick_ms": ticks,
           "hangs": len(soak.hangs), "hang_events": soak.hangs,
           "errors": len(errors), "error_events": errors,
           "nodes": nodes, "lift_records": lifts, "samples": sampler.samples}
    if driver == CLOSED_LOOP:
        out["outcomes"] = dict(Counter(r.get("outcome", "error") for r in lifts))
        out["dropped"] = sum(bool(r.get("dropped")) for r in lifts)
    return out


def plot_soak(res: dict, path: Path) -> Path:
    """RSS per node over time, and each lift's tick latency median and p99."""
    from dexgrip_ros.cliutil import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    names = list(res["nodes"])
    for name in names:
        rows = [(r["t"], r[name][0]) for r in res["samples"] if name in r]
        if rows:
            t, rss = zip(*rows, strict=True)
            ax[0].plot(np.array(t) / 60, rss, lw=1.2, marker=".", ms=3, label=name)
    ax[0].axvline(res["warm_s"] / 60, color="0.6", ls=":", lw=1, label="warm-up end")
    ax[0].set_ylabel("RSS (MB)")
    ax[0].legend(fontsize=7, loc="center right")
    recs = [r for r in res["lift_records"] if r.get("ticks")]
    t = np.array([r["t_s"] for r in recs]) / 60
    ax[1].plot(t, [r["tick_ms_median"] for r in recs], ".", ms=3, label="median per lift")
    ax[1].plot(t, [r["tick_ms_p99"] for r in recs], ".", ms=3, label="p99 per lift")
    for h in res["hang_events"]:
        ax[1].axvline(next((r["t_s"] for r in recs if r["lift"] == h["lift"]), 0) / 60,
                      color="tab:red", lw=0.8)
    ax[1].set_ylabel("tick latency (ms)")
    ax[1].set_xlabel("time (min)")
    ax[1].set_yscale("log")
    ax[1].legend(fontsize=7)
    for a in ax:
        a.grid(alpha=0.3)
    la = res["load_average"]["start"]
    fig.suptitle(f"dexgrip soak ({res['mode']}): {res['lifts']} lifts in "
                 f"{res['elapsed_s'] / 60:.1f} min, {res['hangs']} hangs, {res['errors']} "
                 f"errors; load average at start {la[0]:.1f}", fontsize=10)
    return save_figure(fig, path)
