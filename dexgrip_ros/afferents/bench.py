"""Benchmark of the afferent population model: unit-steps per second, single core.

A population of about N units (one big taxel grid with the default layout:
one FA-I and one SA-I per taxel, SA-II every 3 taxels, one FA-II) is fed a
grip-lift-like force stream — every taxel in contact, pressed, loaded
tangentially and released, with a 0.2 mN tactile sensor's noise — in blocks of
``block`` samples (a node message), as float32 frames. Real-time factor =
simulated time / wall time (median of ``repeats``, the sizes timed in turn
within each repeat; the kernel's compile/load is done before timing).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from dexgrip_ros.afferents.model import AfferentPopulation

DEFAULT_UNITS = (1000, 17000, 100000)


def grid_for_units(n_units: int) -> tuple[int, int]:
    """A near-square grid whose default population has about ``n_units`` units."""
    best = None
    for rows in range(1, int(math.sqrt(n_units)) + 2):
        cols = max(1, round((n_units - 1) / (2.11 * rows)))
        for c in (cols - 1, cols, cols + 1):
            if c < 1:
                continue
            n = _units(rows, c)
            key = (abs(n - n_units) > 0.005 * n_units, abs(rows - c), abs(n - n_units))
            if best is None or key < best[0]:
                best = (key, (rows, c))
    return best[1]


def _units(rows: int, cols: int) -> int:
    k = lambda n: (n - 1) // 3 + 1  # noqa: E731 - SA-II lattice count
    return 2 * rows * cols + k(rows) * k(cols) + 1


def stimulus(rows: int, cols: int, n: int, dt: float = 1e-3, seed: int = 0):
    """Press-hold-release frames (float32), repeated every 0.5 s.

    0.1 s ramps, 0.02-0.04 N per taxel, tangential load 0.3 x normal, and the
    noise of a 0.2 mN tactile sensor (per sample) on every taxel, so that every unit
    keeps working: a worst case.
    """
    t = np.arange(n) * dt % 0.5
    env = np.clip(np.minimum(t / 0.1, (0.5 - t) / 0.1), 0, 1).astype(np.float32)
    rng = np.random.default_rng(seed)
    spatial = (0.02 + 0.02 * rng.random((rows, cols))).astype(np.float32)
    z = env[:, None, None] * spatial[None]
    z += rng.normal(0, 2e-4, z.shape).astype(np.float32)
    np.maximum(z, 0, out=z)
    x = 0.3 * z + rng.normal(0, 2e-4, z.shape).astype(np.float32)
    y = rng.normal(0, 2e-4, z.shape).astype(np.float32)
    return z, x, y


def _timed_run(pop: AfferentPopulation, frames, block: int) -> tuple[float, int]:
    """Wall time of one pass over the frames from a reset population, and its spikes."""
    z, x, y = frames
    pop.reset()
    spikes = 0
    t0 = time.perf_counter()
    for i in range(0, len(z), block):
        spikes += len(pop.process(z[i:i + block], x[i:i + block], y[i:i + block]))
    return time.perf_counter() - t0, spikes


def run_bench(units=DEFAULT_UNITS, duration_s: float = 0.5, block: int = 10,
              repeats: int = 5, dt: float = 1e-3, seed: int = 0) -> dict[str, Any]:
    """Benchmark every size in ``units`` side by side (single-threaded kernel).

    All populations are built and warmed up first (the first call loads or
    compiles the kernel: not timed); then each repeat times every size in
    turn, so a change of machine load affects all sizes alike. Reported:
    the median over the repeats (and every run).
    """
    setups = []
    warm_s = []
    for n_units in units:
        rows, cols = grid_for_units(n_units)
        n = max(block, int(round(duration_s / dt)))
        frames = stimulus(rows, cols, n, dt, seed)
        pop = AfferentPopulation(rows, cols, dt=dt, seed=seed)
        t0 = time.perf_counter()
        pop.process(*(f[:block] for f in frames))  # warm-up: kernel compiled or loaded
        warm_s.append(time.perf_counter() - t0)
        setups.append((n_units, rows, cols, n, frames, pop))
    times: list[list[float]] = [[] for _ in setups]
    spikes = [0] * len(setups)
    for _ in range(repeats):
        for k, (_, _, _, _, frames, pop) in enumerate(setups):
            wall, spikes[k] = _timed_run(pop, frames, block)
            times[k].append(wall)
    results = []
    for k, (n_units, rows, cols, n, _, pop) in enumerate(setups):
        wall = float(np.median(times[k]))
        sim_s = n * dt
        results.append({
            "units": pop.n_units, "requested_units": n_units, "grid": [rows, cols],
            "dt": dt, "block_samples": block, "simulated_s": sim_s, "repeats": repeats,
            "wall_s_median": wall, "wall_s_all": times[k], "warmup_s": warm_s[k],
            "unit_steps_per_s": pop.n_units * n / wall,
            "real_time_factor": sim_s / wall,
            "mean_rate_hz": spikes[k] / pop.n_units / sim_s})
    return {"benchmark": "afferents", "target": "17000 units >= 10x real time at dt = 1 ms",
            "implementation": "numba kernel, single-threaded", "results": results}
