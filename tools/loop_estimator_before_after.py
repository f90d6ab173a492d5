"""The in-loop slip estimator of another revision and this checkout's, side by side.

Loads ``dexgrip_ros/estimation/loop.py`` and ``online.py`` as they are at ``REV``
(``git show``; the rest of the package is this checkout's) and times both versions in
one process, interleaved (before, after, after, before, ...), on the blocks of
``dexgrip bench estimators`` (``estimation/bench.py``: the afferent benchmark's
stimulus on a 19 x 19 digit, 10 ms ticks): ``LoopSlipEstimator.update`` per tick
(``loop_update_us``) and ``OnlineEstimators`` per digit and tick (``online_tick_us``,
estimator_node's core). Medians over every tick of every round, the CPU time per call,
the load average before and after, and whether the two versions' outputs are equal
(shares, alarm, onset; every SlipEstimate)::

    OPENBLAS_NUM_THREADS=1 nice -n 10 .venv/bin/python tools/loop_estimator_before_after.py 3823d74
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _module_at(rev: str, path: str, name: str):
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{path}"], check=True,
                         capture_output=True, text=True).stdout
    with tempfile.TemporaryDirectory() as d:   # the module runs from it, then it goes
        tmp = Path(d) / f"{name}.py"
        tmp.write_text(src)
        spec = importlib.util.spec_from_file_location(name, tmp)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return mod


def _blocks(ticks: int):
    from dexgrip_ros.afferents.bench import stimulus
    from dexgrip_ros.afferents.model import AfferentPopulation
    from dexgrip_ros.core.constants import DIGITS
    from dexgrip_ros.core.sensing import TaxelBlock, UnitTable

    rows = cols = 19
    per = 10
    pop = AfferentPopulation(rows, cols, dt=1e-3, seed=0)
    z, x, y = stimulus(rows, cols, ticks)
    items = []
    for i in range(ticks // per):
        sl = slice(i * per, (i + 1) * per)
        spikes = pop.process(z[sl], x[sl], y[sl], t0=i * per * 1e-3)
        items.append([(TaxelBlock(d, i, i * per * 1e-3, 1e-3, 1e-3, z[sl], x[sl], y[sl]),
                       spikes) for d in DIGITS])
    return UnitTable.from_units(pop.units), items


def _loop_pass(est, items):
    est.reset()
    times, out = [], []
    c0 = time.process_time()
    for tick in items:
        taxels, spikes = tick[0]
        t0 = time.perf_counter()
        share = est.update(spikes, taxels)
        times.append(time.perf_counter() - t0)
        out.append((share, est.slipping, est.onset))
    return times, (time.process_time() - c0) / len(items), out


def _online_pass(core, units, items):
    core.reset()
    times, out = [], []
    c0 = time.process_time()
    for tick in items:
        t0 = time.perf_counter()
        got = []
        for taxels, _spikes in tick:
            got += core.add_taxels(taxels)
        for taxels, spikes in tick:
            got += core.add_spikes(taxels.digit, units, spikes)
        times.append((time.perf_counter() - t0) / len(tick))
        out += got
    return times, (time.process_time() - c0) / (len(items) * len(items[0])), out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", help="the revision to compare with (e.g. main, 3823d74)")
    ap.add_argument("--rounds", type=int, default=6, help="passes of each version (6)")
    ap.add_argument("--ticks", type=int, default=2000, help="1 ms samples per pass (2000)")
    args = ap.parse_args(argv)

    from dexgrip_ros.estimation import loop, online

    old_loop = _module_at(args.rev, "dexgrip_ros/estimation/loop.py", "loop_before")
    old_online = _module_at(args.rev, "dexgrip_ros/estimation/online.py", "online_before")
    old_online.LoopSlipEstimator = old_loop.LoopSlipEstimator
    units, items = _blocks(args.ticks)
    versions = {
        "before": (old_loop.LoopSlipEstimator.from_file(None, units, dt=1e-3),
                   old_online.OnlineEstimators(friction_model=False)),
        "after": (loop.LoopSlipEstimator.from_file(None, units, dt=1e-3),
                  online.OnlineEstimators(friction_model=False)),
    }
    load0 = os.getloadavg()
    res = {k: {"loop": [], "loop_cpu": [], "online": [], "online_cpu": []} for k in versions}
    outs: dict[str, dict[str, list]] = {k: {} for k in versions}
    for r in range(args.rounds):
        order = list(versions) if r % 2 == 0 else list(reversed(versions))
        for k in order:
            est, core = versions[k]
            t, cpu, out = _loop_pass(est, items)
            res[k]["loop"] += t
            res[k]["loop_cpu"].append(cpu)
            outs[k]["loop"] = out
            t, cpu, out = _online_pass(core, units, items)
            res[k]["online"] += t
            res[k]["online_cpu"].append(cpu)
            outs[k]["online"] = out
    load1 = os.getloadavg()
    doc = {"rev": args.rev, "rounds": args.rounds, "ticks": len(items),
           "load_average_before": load0, "load_average_after": load1}
    for k, v in res.items():
        doc[k] = {"loop_update_us_median": float(np.median(v["loop"]) * 1e6),
                  "loop_update_us_p90": float(np.percentile(v["loop"], 90) * 1e6),
                  "loop_update_cpu_us": float(np.median(v["loop_cpu"]) * 1e6),
                  "online_tick_us_median": float(np.median(v["online"]) * 1e6),
                  "online_tick_us_p90": float(np.percentile(v["online"], 90) * 1e6),
                  "online_tick_cpu_us": float(np.median(v["online_cpu"]) * 1e6)}
    for key in ("loop_update_us_median", "online_tick_us_median"):
        doc[f"ratio_{key}"] = doc["before"][key] / doc["after"][key]
    doc["loop_outputs_identical"] = outs["before"]["loop"] == outs["after"]["loop"]
    doc["online_outputs_identical"] = outs["before"]["online"] == outs["after"]["online"]
    doc["loop_share_max_abs_diff"] = float(max(
        abs(a[0] - b[0]) for a, b in zip(outs["before"]["loop"], outs["after"]["loop"],
                                         strict=True)))
    print(json.dumps(doc, indent=1))
    return 0 if doc["loop_outputs_identical"] and doc["online_outputs_identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
