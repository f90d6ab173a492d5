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

``starts``: N consecutive multi-process starts, each to a few ticks, of the scripted
lockstep graph (sim, afferent, memory) or of the whole lift graph (with estimator and
controller, one short Lift goal of the phase controller to its end); then every
process is stopped and none may be left. A start that times out (peers never
matched, a service, a tick or the goal never answered) is a hang; one with a node
that exits, needs more than SIGINT to stop or leaves a process, a failure.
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


#: The graphs ``dexgrip bench starts --graph`` brings up.
STARTS_GRAPHS = ("scripted", "lift")
#: The Lift goal of a lift-graph start: short (5 mm up, no hold), a whole lift all the
#: same (approach, grip, load, lift-off, replace, release; memory updated at the end):
#: about 220 ticks, 3 s of wall time as processes at a load average of 4.
START_GOAL = (0.005, 0.0)
#: Default start-up bound per graph (s): the lift graph's six processes took 26.5 s to
#: match under a load average of 9 (docs/ROBUSTNESS.md, the closed-loop soak).
READY_TIMEOUT_S = {"scripted": 30.0, "lift": 90.0}
#: Phrases of the errors that are a timeout, i.e. a hang (besides LockstepTimeout).
HANG_PHRASES = ("not ready after", "did not answer", "did not end within", "stalled",
                "is not available", "no percept after")


def leftover_processes(sessions=()) -> list[str]:
    """Processes this one started that still exist, as ``name (pid …, state)``.

    Its children (running, or exited and not reaped), and any process in one of the
    session ids ``sessions``: a node process leads its own session, so whatever it
    started has its pid as session id, also once reparented.
    """
    me, left = os.getpid(), []
    sessions = set(sessions)
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == me:
            continue
        try:
            comm, rest = (d / "stat").read_text().rsplit(")", 1)
        except OSError:
            continue
        f = rest.split()      # state, ppid, pgrp, session, ...
        if int(f[1]) == me or int(f[3]) in sessions:
            left.append(f"{comm.split('(', 1)[1]} (pid {d.name}, {f[0]})")
    return left


def _start_scripted(record: dict, ticks: int, ready_timeout: float, log_dir) -> None:
    """One start of the scripted lockstep graph: reset, peers matched, ``ticks`` ticks."""
    from dexgrip_ros.lockstep import scene_request, scripted_lift

    req, spec = scene_request()
    t0 = time.monotonic()
    with lockstep_session("processes", log_dir=log_dir) as client:
        record["children"] = list(client.processes.children)
        res = client.reset_scene(req)
        if not res.success:
            raise UserError(f"reset_scene failed: {res.message}")
        client.wait_ready(ready_timeout)
        record["startup_s"] = time.monotonic() - t0
        record["ticks"] = scripted_lift(client, spec, SAMPLES_PER_TICK, DT_S, ticks=ticks,
                                        show_progress=False)
        record["closing"] = time.monotonic()


def _start_lift(record: dict, ticks: int | None, ready_timeout: float, log_dir) -> None:
    """One start of the lift graph: every node up and matched, one short Lift goal.

    The goal (:data:`START_GOAL`, the phase controller) must end without aborting,
    after at least ``ticks`` ticks.
    """
    from dexgrip_ros.control.api import LiftGoal
    from dexgrip_ros.liftgraph import GraphOptions, LiftGraph
    from dexgrip_ros.lockstep import scene_request

    _, spec = scene_request()
    with LiftGraph(GraphOptions(processes=True, log_dir=log_dir, controller="phase",
                                ready_timeout_s=ready_timeout)) as graph:
        record["children"] = list(graph.procs.children)
        record["startup_s"] = graph.startup_s
        res = graph.lift(spec, "phase", LiftGoal(*START_GOAL), timeout=120.0)
        r = res.report
        record.update({"ticks": res.ticks, "outcome": r.outcome, "goal_s": res.wall_s})
        if r.outcome == "aborted":
            raise UserError(f"the goal aborted at tick {res.ticks}: {r.reason}")
        if res.ticks < (ticks or 1):
            raise UserError(f"the goal ended {r.outcome} after {res.ticks} tick(s), "
                            f"fewer than {ticks}")
        record["closing"] = time.monotonic()


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if isinstance(exc, UserError) else f"{type(exc).__name__}: {text}"


def bench_starts(starts: int = 100, ticks: int = 5, ready_timeout: float | None = None,
                 graph: str = "scripted", log_dir: Path | None = None) -> dict:
    """``starts`` consecutive multi-process starts of ``graph``; hangs and failures counted.

    ``scripted``: sim, afferent and memory nodes, the scene reset, peers matched,
    ``ticks`` lockstep ticks of the scripted lift. ``lift``: the whole lift graph
    (:class:`~dexgrip_ros.liftgraph.LiftGraph` as processes: memory, sim in lockstep,
    afferent, estimator, controller), every hop matched and the Lift action server
    up, then one short goal (:data:`START_GOAL`) of the phase controller to its end
    (its percept from sim_node, its prior from memory_node, memory updated at the
    end); it must not abort and must run at least ``ticks`` ticks. Each start ends with
    every process stopped (SIGINT, escalating) and checked: a node that needed SIGTERM
    or SIGKILL, or any process left, fails the start. A failure is a *hang* when
    something did not come in time (readiness, a service, a tick, the goal), else a
    *failure*; each has a one-line reason. ``ready_timeout``: the bound of start-up
    (default :data:`READY_TIMEOUT_S` of the graph). ``log_dir``: each start's node logs in
    ``log_dir/start-<i>/`` (kept for the failed starts only).
    """
    import shutil

    from dexgrip_ros.cliutil import progress
    from dexgrip_ros.lockstep import LockstepTimeout

    if graph not in STARTS_GRAPHS:
        raise UserError(f"graph must be one of {', '.join(STARTS_GRAPHS)}, got {graph!r}")
    run = _start_scripted if graph == "scripted" else _start_lift
    ready_timeout = READY_TIMEOUT_S[graph] if ready_timeout is None else ready_timeout
    load0 = os.getloadavg()
    startup, shutdown, failures, outcomes = [], [], [], {}
    goal_ticks, goal_s = [], []
    for i in progress(range(starts), total=starts, desc=f"{graph} starts"):
        logs = None
        if log_dir is not None:
            logs = Path(log_dir) / f"start-{i}"
            logs.mkdir(parents=True, exist_ok=True)
        record: dict = {}
        t0 = time.monotonic()
        problem = kind = None
        try:
            run(record, ticks, ready_timeout, logs)
        except Exception as exc:      # counted, one line each; the next start goes on
            problem = _one_line(exc)
            kind = "hang" if isinstance(exc, LockstepTimeout) or any(
                p in problem for p in HANG_PHRASES) else "failure"
        if "startup_s" in record:
            startup.append(record["startup_s"])
        if "closing" in record:
            shutdown.append(time.monotonic() - record["closing"])
        if "outcome" in record:
            outcomes[record["outcome"]] = outcomes.get(record["outcome"], 0) + 1
            goal_ticks.append(record["ticks"])
            goal_s.append(record["goal_s"])
        children = record.get("children", [])
        unclean = [f"{c.name} exited {c.proc.returncode}" for c in children
                   if c.proc is not None and c.proc.returncode not in (0, None)]
        left = leftover_processes(c.proc.pid for c in children if c.proc is not None)
        after = ([f"not stopped by SIGINT: {', '.join(unclean)}"] if unclean else []) \
            + ([f"process(es) left: {', '.join(left)}"] if left else [])
        if after:
            kind = kind or "failure"
            problem = "; ".join([problem] * (problem is not None) + after)
        if problem is not None:
            failures.append({"start": i, "kind": kind, "after_s": time.monotonic() - t0,
                             "error": problem, "ticks": record.get("ticks"),
                             "logs": str(logs) if logs else None})
        elif logs is not None:
            shutil.rmtree(logs, ignore_errors=True)
    s, d = np.asarray(startup, float), np.asarray(shutdown, float)

    def stats(a):
        return {"median": float(np.median(a)) if a.size else None,
                "max": float(a.max()) if a.size else None}

    out = {"graph": graph, "starts": starts, "ticks": ticks, "ready_timeout_s": ready_timeout,
           "clean": starts - len(failures),
           "hangs": sum(f["kind"] == "hang" for f in failures),
           "failed": sum(f["kind"] == "failure" for f in failures),
           "failures": failures, "startup_s": stats(s), "shutdown_s": stats(d),
           "load_average": {"start": list(load0), "end": list(os.getloadavg())},
           "cpus": os.cpu_count()}
    if graph == "lift":
        goal_s = np.asarray(goal_s, float)
        out.update({"goal": {"target_height_m": START_GOAL[0],
                             "hold_duration_s": START_GOAL[1]},
                    "outcomes": outcomes, "goal_ticks": stats(np.asarray(goal_ticks, float)),
                    "goal_s": stats(goal_s)})
    return out
