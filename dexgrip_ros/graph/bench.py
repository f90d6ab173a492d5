"""``dexgrip bench graph`` and ``dexgrip bench starts``: the lockstep graph's speed and start-up.

``graph``: the scripted lockstep lift (``control/scripted.py``, 250 ticks of 10 ms)
through sim_node, afferent_node and memory_node, alternately composed in this
process (one executor, the lockstep client's node included) and as one process per
node (the client in this process). A tick is the client's wall time from publishing
tick k's command to holding tick k's taxels, spikes and pose; start-up (processes
up, scene reset, peers matched) is measured apart. Both ways must give the same
lift (``identical``). ``cpu_ms_per_tick`` is the CPU the whole graph (this process
and the node processes) spends per tick: unlike wall time, it hardly depends on
what else the machine runs.

``starts``: N consecutive multi-process starts, each to a few ticks; a start that
times out (peers never matched, a tick never complete) is a hang.
"""

from __future__ import annotations

import os
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from dexgrip_ros.errors import UserError

MODES = ("composed", "processes")
SAMPLES_PER_TICK = 10
DT_S = 1e-3


@contextmanager
def lockstep_session(mode: str, seed: int = 0, log_dir: Path | None = None):
    """A lockstep graph (``mode`` composed or processes) and a client; yields the client.

    Everything is torn down on exit, also after an error.
    """
    import rclpy
    from rclpy.context import Context

    from dexgrip_ros.compose import NodeProcesses, compose, lockstep_graph, private_domain
    from dexgrip_ros.lockstep import LockstepClient, default_streams, truth_streams
    from dexgrip_ros.nodeutil import make_executor

    if mode not in MODES:
        raise UserError(f"mode must be one of {', '.join(MODES)}, got '{mode}'")
    private_domain()
    with tempfile.TemporaryDirectory(prefix="dexgrip-graph-bench-") as tmp:
        specs = lockstep_graph(SAMPLES_PER_TICK, database=Path(tmp) / "memory.sqlite3",
                               seed=seed)
        context = Context()
        rclpy.init(context=context)
        executor = make_executor(context)
        graph = procs = node = None
        try:
            if mode == "composed":
                graph = compose(specs, context, executor)
            else:
                procs = NodeProcesses(specs, log_dir=log_dir)
            node = rclpy.create_node("lockstep_client", context=context)
            executor.add_node(node)
            client = LockstepClient(node, executor,
                                    streams=default_streams() + truth_streams())
            client.processes = procs
            yield client
        finally:
            if node is not None:
                executor.remove_node(node)
                node.destroy_node()
            if graph is not None:
                graph.close()
            else:
                executor.shutdown()
            if procs is not None:
                procs.close()
            rclpy.try_shutdown(context=context)


def cpu_seconds(pids=()) -> float:
    """CPU time (user + system) of this process and of the processes ``pids``, in s.

    Why: on a shared, loaded machine a tick's wall time swings 2x from minute to
    minute; the CPU it costs does not.
    """
    total = time.process_time()
    tick = os.sysconf("SC_CLK_TCK")
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick   # utime, stime
    return total


def lift_once(mode: str, material: str = "wood", mass_kg: float = 0.2, seed: int = 0,
              ticks: int | None = None) -> dict:
    """One scripted lockstep lift; start-up, per-tick times and the lift's outcome."""
    from dexgrip_ros.lockstep import lift_outcome, scene_request, scripted_lift
    from dexgrip_ros.nodeutil import freeze_startup_objects

    req, spec = scene_request(material, mass_kg, seed)
    t0 = time.monotonic()
    with lockstep_session(mode, seed) as client:
        res = client.reset_scene(req)
        if not res.success:
            raise UserError(f"reset_scene failed: {res.message}")
        client.wait_ready()
        startup = time.monotonic() - t0
        freeze_startup_objects()
        pids = [p.pid for p in client.processes.procs] if client.processes else []
        cpu0 = cpu_seconds(pids)
        n = scripted_lift(client, spec, SAMPLES_PER_TICK, DT_S, ticks=ticks,
                          show_progress=False)
        cpu = cpu_seconds(pids) - cpu0
        return {"mode": mode, "startup_s": startup, "ticks": n, "tick_s": list(client.tick_s),
                "cpu_ms_per_tick": cpu / n * 1e3, "outcome": lift_outcome(client.received)}


def _mode_summary(runs: list[dict]) -> dict:
    from dexgrip_ros.lockstep import tick_summary

    tick_s = [t for r in runs for t in r["tick_s"]]
    sim_s = sum(r["ticks"] for r in runs) * SAMPLES_PER_TICK * DT_S
    return {"tick_ms": tick_summary(tick_s),
            "tick_ms_series": [[t * 1e3 for t in r["tick_s"]] for r in runs],
            "tick_ms_median_per_run": [tick_summary(r["tick_s"])["median"] for r in runs],
            "real_time_factor": sim_s / sum(tick_s),
            "cpu_ms_per_tick": float(np.median([r["cpu_ms_per_tick"] for r in runs])),
            "startup_s": [r["startup_s"] for r in runs]}


def bench_graph(rounds: int = 3, modes=MODES, material: str = "wood",
                mass_kg: float = 0.2, seed: int = 0) -> dict:
    """``rounds`` lifts per mode, the modes alternating; pooled tick statistics per mode."""
    from dexgrip_ros.cliutil import progress

    runs: dict[str, list[dict]] = {m: [] for m in modes}
    order = [m for _ in range(rounds) for m in modes]
    for mode in progress(order, total=len(order), desc="graph lifts"):
        runs[mode].append(lift_once(mode, material, mass_kg, seed))
    outcomes = [r["outcome"] for rs in runs.values() for r in rs]
    out = {m: _mode_summary(rs) for m, rs in runs.items()}
    out.update({"rounds": rounds, "ticks_per_lift": runs[modes[0]][0]["ticks"],
                "tick_sim_s": SAMPLES_PER_TICK * DT_S,
                "executor": os.environ.get("DEXGRIP_EXECUTOR", "events"),
                "identical": all(o == outcomes[0] for o in outcomes),
                "outcome": outcomes[0]})
    return out


def plot_graph_bench(res: dict, path: Path) -> None:
    """Per-tick wall time through the lift, each mode and round, and their distributions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = [m for m in MODES if m in res]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [2.2, 1]})
    colors = {"composed": "tab:blue", "processes": "tab:orange"}
    for m in modes:
        for i, series in enumerate(res[m]["tick_ms_series"]):
            ax[0].plot(series, lw=0.7, color=colors[m], alpha=0.8,
                       label=m if i == 0 else None)
        pooled = [t for series in res[m]["tick_ms_series"] for t in series]
        t = res[m]["tick_ms"]
        ax[1].hist(pooled, bins=60, range=(0, max(20.0, t["p99"] * 1.2)), histtype="step",
                   color=colors[m], label=f"{m}: median {t['median']:.2f}, p99 {t['p99']:.1f} ms")
    ax[0].set_xlabel("tick")
    ax[0].set_ylabel("tick wall time (ms)")
    ax[0].legend(fontsize=8)
    ax[1].set_xlabel("tick wall time (ms)")
    ax[1].set_ylabel("ticks")
    ax[1].legend(fontsize=7)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"Scripted lockstep lift through the graph ({res['rounds']} rounds per mode, "
                 f"{res['executor']} executor)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def bench_starts(starts: int = 100, ticks: int = 5, ready_timeout: float = 30.0) -> dict:
    """``starts`` consecutive multi-process starts to ``ticks`` ticks; hangs counted."""
    from dexgrip_ros.cliutil import progress
    from dexgrip_ros.lockstep import scene_request, scripted_lift

    req, spec = scene_request()
    startup, failures = [], []
    for i in progress(range(starts), total=starts, desc="starts"):
        t0 = time.monotonic()
        try:
            with lockstep_session("processes") as client:
                res = client.reset_scene(req)
                if not res.success:
                    raise UserError(f"reset_scene failed: {res.message}")
                client.wait_ready(ready_timeout)
                startup.append(time.monotonic() - t0)
                scripted_lift(client, spec, SAMPLES_PER_TICK, DT_S, ticks=ticks,
                              show_progress=False)
        except UserError as exc:
            failures.append({"start": i, "after_s": time.monotonic() - t0, "error": str(exc)})
    s = np.asarray(startup, float)
    return {"starts": starts, "ticks": ticks, "hangs": len(failures), "failures": failures,
            "startup_s": {"median": float(np.median(s)) if s.size else None,
                          "max": float(s.max()) if s.size else None}}
