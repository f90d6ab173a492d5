"""``dexgrip bench loop``: what the closed loop costs through the node graph.

Per mode (composed: every node in one process on one EventsExecutor; processes: one
process per node) it runs one warm-up lift and ``lifts`` measured lifts of the standard
0.2 kg plastic box, and times every tick's messages: both digits' TaxelArray (sim_node),
AfferentSpikes (afferent_node), SlipEstimate (estimator_node) and the GripCommand of the
next tick (controller_node). From those:

* ``latency_ms``: from the first TaxelArray of tick k to the GripCommand of tick
  k+1 that answers it (median, p99) -- end to end;
* ``hops_ms``: afferent (taxels -> spikes), estimator (spikes -> slip estimate),
  controller (the last input of tick k -> the command);
* ``tick_ms``: wall time between successive commands; ``real_time_factor``: sim time
  over wall time of the lift's ticks;
* ``cpu_ms_per_tick``: CPU time per tick of each node process (processes) or of the
  one process (composed), from /proc.

Two observers (``observer``):

* ``trace`` (the default): the nodes stamp their own publications
  (:mod:`dexgrip_ros.tracing`: a TaxelArray as its publish starts, the spikes, slip
  estimates and command once sent, on CLOCK_MONOTONIC), and the lift client only sends
  the goal and reads the result. This is the loop as it runs in a robot: nobody else
  takes its messages, and sim_node builds no ground truth (it does only for a reader).
* ``client``: the lift client subscribes to the streams and stamps each message as it
  arrives (``time.perf_counter``), and scores the lift from the ground truth, as
  ``dexgrip lift`` does. Each figure then includes one DDS delivery to the client, and
  the client's ≈ 14 deliveries a tick (and the ground truth built for it) are part of
  the load measured; composed, a stamp can wait behind another node's callback.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.errors import UserError

OBSERVERS = ("trace", "client")


def _stats(values) -> dict[str, float]:
    a = np.asarray([v for v in values if v is not None and np.isfinite(v)], float) * 1e3
    if a.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max()), "n": int(a.size)}


def latencies(arrival: dict[str, dict[int, float]], ticks: int,
              estimates: bool) -> dict[str, list[float]]:
    """Per tick (s): end to end, per hop and tick time, from the arrival stamps."""
    cmd = arrival.get("command", {})
    out: dict[str, list[float]] = {"e2e": [], "afferent": [], "estimator": [],
                                   "controller": [], "tick": []}
    for k in range(ticks):
        if k + 1 not in cmd:
            continue
        tax = [arrival.get(f"taxels/{d}", {}).get(k) for d in DIGITS]
        spk = [arrival.get(f"spikes/{d}", {}).get(k) for d in DIGITS]
        if None in tax or None in spk:
            continue
        inputs = tax + spk
        out["e2e"].append(cmd[k + 1] - min(tax))
        out["afferent"].append(max(spk) - max(tax))
        if estimates:
            slp = [arrival.get(f"slip/{d}", {}).get(k) for d in DIGITS]
            if None not in slp:
                out["estimator"].append(max(slp) - max(spk))
                inputs += slp
        out["controller"].append(cmd[k + 1] - max(inputs))
        if k in cmd:
            out["tick"].append(cmd[k + 1] - cmd[k])
    return out


#: the traced streams, as ``latencies`` names them, and the node that stamps each
TRACED = {"command": "controller_node/command",
          **{f"{s}/{d}": f"{node}/{s}/{d}" for d in DIGITS
             for s, node in (("taxels", "sim_node"), ("spikes", "afferent_node"),
                             ("slip", "estimator_node"))}}


def traced_lifts(traces: dict[str, list[dict[int, float]]], lifts: int,
                 estimates: bool) -> list[dict[str, dict[int, float]]]:
    """The traces cut into ``lifts`` lifts, each keyed as ``latencies`` wants it.

    Every stream must hold exactly ``lifts`` runs of rising ticks (one per lift): a node
    that missed a lift, or a stream never stamped, is a UserError, not a silent gap.
    """
    need = {k: v for k, v in TRACED.items() if estimates or not k.startswith("slip/")}
    out: list[dict[str, dict[int, float]]] = [{} for _ in range(lifts)]
    for name, key in need.items():
        runs = traces.get(key)
        if runs is None:
            raise UserError(f"bench loop: no trace of {key} (was the node traced?)")
        if len(runs) != lifts:
            raise UserError(f"bench loop: {key} traced {len(runs)} lift(s), expected {lifts}")
        for i, run in enumerate(runs):
            out[i][name] = run
    return out


def bench_loop(modes=("composed", "processes"), lifts: int = 1,
               controller: str = "phase", observer: str = "trace") -> dict[str, Any]:
    """Run the benchmark; the JSON of ``dexgrip bench loop``."""
    from dexgrip_ros.control.baselines import truth_of
    from dexgrip_ros.control.suite import object_from_dict
    from dexgrip_ros.liftgraph import GraphOptions, LiftGraph
    from dexgrip_ros.tracing import read_traces, tracing

    if observer not in OBSERVERS:
        raise UserError(f"bench loop: observer must be one of {', '.join(OBSERVERS)}, "
                        f"got {observer!r}")
    spec = object_from_dict({"name": "plastic_200g", "material": "plastic",
                             "mass_kg": 0.2}).spec
    truth = truth_of(spec) if controller != "phase" else None
    out: dict[str, Any] = {"controller": controller, "lifts": lifts, "observer": observer,
                           "load_average": list(os.getloadavg()), "object": spec.to_dict()}
    traced = observer == "trace"
    for mode in modes:
        opts = GraphOptions(processes=mode == "processes", timing=not traced,
                            scoring=not traced, controller=controller)
        raw: dict[str, list[float]] = {}
        ticks = 0
        outcomes = []
        with tracing(traced) as tdir:   # read by each node as it is built
            with LiftGraph(opts) as graph:
                graph.lift(spec, controller, truth=truth)   # warm-up: caches, JIT, matches
                cpu0 = graph.cpu_s()
                per_lift = []
                for i in range(lifts):
                    res = graph.lift(spec, controller, seed=i + 1, truth=truth)
                    outcomes.append(res.report.outcome)
                    per_lift.append(res.ticks)
                    if not traced:
                        arrival = graph.col.arrival
                        for k, v in latencies(arrival, res.ticks, graph.require).items():
                            raw.setdefault(k, []).extend(v)
                    ticks += res.ticks
                cpu1 = graph.cpu_s()
                tick_s = graph.opts.samples_per_tick * 1e-3
                startup = graph.startup_s
                require = graph.require
            if tdir is not None:   # the nodes wrote their traces as they were destroyed
                runs = traced_lifts(read_traces(tdir), lifts + 1, require)[1:]
                for stamps, n in zip(runs, per_lift, strict=True):
                    for k, v in latencies(stamps, n, require).items():
                        raw.setdefault(k, []).extend(v)
        wall = float(np.sum(raw.get("tick", [])))
        hops = {h: _stats(raw.get(h, [])) for h in ("afferent", "estimator", "controller")
                if raw.get(h)}
        out[mode] = {"latency_ms": _stats(raw.get("e2e", [])), "hops_ms": hops,
                     "tick_ms": _stats(raw.get("tick", [])),
                     "real_time_factor": len(raw.get("tick", [])) * tick_s / wall
                     if wall else 0.0,
                     "ticks": ticks, "outcomes": outcomes, "startup_s": startup,
                     "cpu_ms_per_tick": {k: (cpu1[k] - cpu0.get(k, 0.0)) * 1e3 / max(ticks, 1)
                                         for k in cpu1}}
    out["load_average_after"] = list(os.getloadavg())
    return out
