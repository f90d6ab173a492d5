"""Benchmark of the run-time estimators: microseconds per digit and control tick.

A 19 x 19 digit's population is fed the stimulus of the afferent benchmark
(every taxel working, a worst case for the spike counts) in 1 ms blocks; the
spike blocks are made first, then :meth:`SlipEstimator.update` is timed on each
(median over the blocks, ``repeats`` passes). :meth:`FrictionEstimator.estimate`
is timed on a 100-increment press window of the same spikes.
:meth:`LoopSlipEstimator.update` (the in-loop protocol) is timed per 10 ms control
tick: the tick's spike block (10 bins) and its taxel block, the unit table as
``msgconv.spikes_from_msg`` decodes it (:class:`~dexgrip_ros.core.sensing.UnitTable`).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from dexgrip_ros.afferents.bench import stimulus
from dexgrip_ros.afferents.model import AfferentPopulation
from dexgrip_ros.estimation.inference import FrictionEstimator, SlipEstimator

TARGET_US = 100.0


def bench_estimators(ticks: int = 2000, repeats: int = 3, protocol: str = "thesis"
                     ) -> dict[str, Any]:
    rows = cols = 19
    pop = AfferentPopulation(rows, cols, dt=1e-3, seed=0)
    z, x, y = stimulus(rows, cols, ticks)
    blocks = [pop.process(z[i:i + 1], x[i:i + 1], y[i:i + 1]) for i in range(ticks)]
    slip = SlipEstimator.from_file(None, pop.units, dt=1e-3)
    times = []
    for _ in range(repeats):
        slip.reset()
        for b in blocks:
            t0 = time.perf_counter()
            slip.update(b)
            times.append(time.perf_counter() - t0)
    dense = np.vstack([b.dense() for b in blocks[:100]])
    fric = FrictionEstimator.from_file(None, pop.units, protocol=protocol)
    ft = []
    for _ in range(50):
        t0 = time.perf_counter()
        fric.estimate(dense)
        ft.append(time.perf_counter() - t0)
    slip_us = float(np.median(times) * 1e6)
    loop_us = _bench_loop(pop, z, x, y, ticks, repeats)
    online_us = _bench_online(pop, z, x, y, ticks, repeats)
    grasp_us = _bench_grasp(pop, z, x, y, ticks)
    return {"bench": "estimators", "grid": f"{rows}x{cols}", "units": int(pop.n_units),
            "ticks": ticks, "repeats": repeats,
            "slip_update_us": {"median": slip_us, "p90": float(np.percentile(times, 90) * 1e6),
                               "max": float(np.max(times) * 1e6)},
            "friction_estimate_us": {"median": float(np.median(ft) * 1e6)},
            "loop_update_us": loop_us,
            "online_tick_us": online_us,
            "grasp_estimate_us": grasp_us,
            "target_us": TARGET_US,
            "meets_target": slip_us <= TARGET_US and loop_us["median"] <= TARGET_US
            and online_us["median"] <= TARGET_US and grasp_us["median"] <= TARGET_US}


def _bench_grasp(pop, z, x, y, ticks: int) -> dict[str, float]:
    """Microseconds of :meth:`GraspFrictionEstimator.estimate` per digit (one window)."""
    from dexgrip_ros.core.sensing import UnitTable
    from dexgrip_ros.estimation.grasp import GraspFrictionEstimator

    est = GraspFrictionEstimator.from_file(None, UnitTable.from_units(pop.units), dt=1e-3)
    W = est.window_ticks
    per = max(1, min(10, ticks // W))     # 10 ms ticks (shorter if --ticks is small)
    pop.reset()
    blocks = [pop.process(z[i * per:(i + 1) * per], x[i * per:(i + 1) * per],
                          y[i * per:(i + 1) * per]) for i in range(W)]
    times = []
    for _ in range(200):
        t0 = time.perf_counter()
        est.estimate(blocks)
        times.append(time.perf_counter() - t0)
    return {"median": float(np.median(times) * 1e6),
            "p90": float(np.percentile(times, 90) * 1e6), "window_ticks": W}


def _bench_loop(pop, z, x, y, ticks: int, repeats: int) -> dict[str, float]:
    """Microseconds of :meth:`LoopSlipEstimator.update` per 10 ms tick (spikes + taxels)."""
    from dexgrip_ros.core.sensing import TaxelBlock, UnitTable
    from dexgrip_ros.estimation.loop import LoopSlipEstimator

    per = 10
    pop.reset()
    n = ticks // per
    blocks, taxels = [], []
    for i in range(n):
        sl = slice(i * per, (i + 1) * per)
        blocks.append(pop.process(z[sl], x[sl], y[sl]))
        taxels.append(TaxelBlock("thumb", i, i * per * 1e-3, 1e-3, 1e-3, z[sl], x[sl], y[sl]))
    est = LoopSlipEstimator.from_file(None, UnitTable.from_units(pop.units), dt=1e-3)
    times = []
    for _ in range(repeats):
        est.reset()
        for b, tx in zip(blocks, taxels, strict=True):
            t0 = time.perf_counter()
            est.update(b, tx)
            times.append(time.perf_counter() - t0)
    return {"median": float(np.median(times) * 1e6),
            "p90": float(np.percentile(times, 90) * 1e6), "ticks": n}


def _bench_online(pop, z, x, y, ticks: int, repeats: int) -> dict[str, float]:
    """Microseconds per digit and tick in estimator_node's code path (its core).

    :class:`~dexgrip_ros.estimation.online.OnlineEstimators` fed both digits' taxel and
    spike blocks of each 10 ms tick (pairing, slip, onset; the friction window's bookkeeping
    with friction off): the time of a tick's four calls, halved. Message decoding is
    the afferent benchmark's and msgconv's, not counted here.
    """
    from dexgrip_ros.core.constants import DIGITS
    from dexgrip_ros.core.sensing import TaxelBlock, UnitTable
    from dexgrip_ros.estimation.online import OnlineEstimators

    per = 10
    pop.reset()
    units = UnitTable.from_units(pop.units)
    n = ticks // per
    items = []
    for i in range(n):
        sl = slice(i * per, (i + 1) * per)
        spikes = pop.process(z[sl], x[sl], y[sl], t0=i * per * 1e-3)
        items.append([(TaxelBlock(d, i, i * per * 1e-3, 1e-3, 1e-3, z[sl], x[sl], y[sl]), spikes)
                      for d in DIGITS])
    core = OnlineEstimators(friction_model=False)
    times = []
    for _ in range(repeats):
        core.reset()
        for tick in items:
            t0 = time.perf_counter()
            for taxels, _spikes in tick:
                core.add_taxels(taxels)
            for taxels, spikes in tick:
                core.add_spikes(taxels.digit, units, spikes)
            times.append((time.perf_counter() - t0) / len(DIGITS))
    return {"median": float(np.median(times) * 1e6),
            "p90": float(np.percentile(times, 90) * 1e6), "ticks": n}
