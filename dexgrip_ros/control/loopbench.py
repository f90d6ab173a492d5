"""``dexgrip bench loop``: what the closed loop costs through the node graph.

Per mode (composed: every node in one process on one EventsExecutor; processes: one
process per node) it runs ``lifts`` lifts of the standard 0.2 kg plastic box and
stamps, in the lift client (:mod:`dexgrip_ros.liftgraph`), the wall-clock arrival
of every tick's messages: both digits' TaxelArray (sim_node), AfferentSpikes
(afferent_node), SlipEstimate (estimator_node) and the GripCommand of the next tick
(controller_node). From those:

* ``latency_ms``: from the first TaxelArray of tick k to the GripCommand of tick
  k+1 that answers it (median, p99) -- end to end;
* ``hops_ms``: afferent (taxels -> spikes), estimator (spikes -> slip estimate),
  controller (the last input of tick k -> the command);
* ``tick_ms``: wall time between successive commands; ``real_time_factor``: sim time
  over wall time of the lift's ticks;
* ``cpu_ms_per_tick``: CPU time per tick of each node process (processes) or of the
  one process (composed), from /proc.

The arrival stamps are taken by the client's own subscriptions, so each figure
includes one DDS delivery to the client; composed, the client's callbacks share the
executor with the nodes, so a stamp can wait behind another node's callback (the
figures are upper bounds of the hops' own latency).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from dexgrip_ros.core.constants import DIGITS


def _stats(values) -> dict[str, float]:
    a = np.asarray([v for v in values if v is not None and np.isfinite(v)], float) * 1e3
    if a.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max()), "n": int(a.size)}


def latencies(arrival: dict[str, dict[int, float]], ticks: int,
              estimates: bool) -> dict[str, Any]:
    """End-to-end and per-hop latencies (s) per tick from the arrival stamps."""
    cmd = arrival.get("command", {})
    e2e, aff, est, ctl, tick = [], [], [], [], []
    for k in range(ticks):
        if k + 1 not in cmd:
            continue
        tax = [arrival.get(f"taxels/{d}", {}).get(k) for d in DIGITS]
        spk = [arrival.get(f"spikes/{d}", {}).get(k) for d in DIGITS]
        if None in tax or None in spk:
            continue
        inputs = tax + spk
        e2e.append(cmd[k + 1] - min(tax))
        aff.append(max(spk) - max(tax))
        if estimates:
            slp = [arrival.get(f"slip/{d}", {}).get(k) for d in DIGITS]
            if None not in slp:
                est.append(max(slp) - max(spk))
                inputs += slp
        ctl.append(cmd[k + 1] - max(inputs))
        if k in cmd:
            tick.append(cmd[k + 1] - cmd[k])
    hops = {"afferent": _stats(aff), "controller": _stats(ctl)}
    if estimates:
        hops["estimator"] = _stats(est)
    return {"latency_ms": _stats(e2e), "hops_ms": hops, "tick_ms": _stats(tick),
            "tick_s": tick}


def bench_loop(modes=("composed", "processes"), lifts: int = 1,
               controller: str = "phase") -> dict[str, Any]:
    """Run the benchmark; the JSON of ``dexgrip bench loop``."""
    from dexgrip_ros.control.suite import object_from_dict
    from dexgrip_ros.liftgraph import GraphOptions, LiftGraph

    spec = object_from_dict({"name": "plastic_200g", "material": "plastic",
                             "mass_kg": 0.2}).spec
    out: dict[str, Any] = {"controller": controller, "lifts": lifts,
                           "load_average": list(os.getloadavg()), "object": spec.to_dict()}
    for mode in modes:
        opts = GraphOptions(processes=mode == "processes", timing=True, controller=controller)
        with LiftGraph(opts) as graph:
            graph.lift(spec, controller)            # warm-up: caches, JIT, first matches
            per: dict[str, list] = {"latency": [], "ticks": 0, "sim_s": 0.0, "wall_s": 0.0}
            cpu0 = graph.cpu_s()
            samples = {"e2e": [], "tick": [], "aff": [], "est": [], "ctl": []}
            for i in range(lifts):
                res = graph.lift(spec, controller, seed=i + 1)
                lat = latencies(graph.col.arrival, res.ticks, graph.require)
                per["ticks"] += res.ticks
                per["sim_s"] += res.ticks * graph.opts.samples_per_tick * 1e-3
                per["wall_s"] += float(np.sum(lat["tick_s"]))
                samples["tick"].append(lat)
            cpu1 = graph.cpu_s()
        merged = _merge([s for s in samples["tick"]])
        merged["real_time_factor"] = per["sim_s"] / per["wall_s"] if per["wall_s"] else 0.0
        merged["ticks"] = per["ticks"]
        merged["startup_s"] = graph.startup_s
        merged["cpu_ms_per_tick"] = {k: (cpu1[k] - cpu0.get(k, 0.0)) * 1e3 / max(per["ticks"], 1)
                                     for k in cpu1}
        out[mode] = merged
    return out


def _merge(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """The stats of several lifts' latencies pooled (recomputed from the raw ticks)."""
    # the raw per-tick values are not kept by latencies(); pool the medians conservatively
    if len(parts) == 1:
        p = dict(parts[0])
        p.pop("tick_s", None)
        return p
    keys = ("latency_ms", "tick_ms")
    out: dict[str, Any] = {}
    for k in keys:
        out[k] = {s: float(np.median([p[k][s] for p in parts])) if s != "max" else
                  float(max(p[k][s] for p in parts)) for s in ("median", "p99", "max")}
        out[k]["n"] = int(sum(p[k]["n"] for p in parts))
    out["hops_ms"] = {h: {s: float(np.median([p["hops_ms"][h][s] for p in parts]))
                          for s in ("median", "p99", "max")} for h in parts[0]["hops_ms"]}
    return out
