"""Benchmark: real-time factor of the scripted lift, with the step cost split.

A step's cost is split into *physics* (Bullet: the state queries, the step, force
application, and the world's compiled contact geometry, torsion, wrench and
actuator stages, the result), *skin* (the taxel model of both digits, one compiled
kernel) and *recording* (the scripted profile and the copies into the record).
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from importlib import metadata
from typing import Any

from dexgrip_ros.control.scripted import T_END
from dexgrip_ros.sim.lift import scripted_lift
from dexgrip_ros.sim.skin import SkinConfig
from dexgrip_ros.sim.world import GripperWorld

#: Real-time factors the simulator must reach on one core (issue 13).
TARGETS = {"default": 10.0, "29x29": 8.0}
#: The skin's share of a step, both digits (µs; issue 13).
SKIN_TARGET_US = 25.0


def machine_info() -> dict[str, Any]:
    info: dict[str, Any] = {"platform": platform.platform(), "machine": platform.machine(),
                            "python": sys.version.split()[0], "cpu_count": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    for pkg in ("numpy", "pybullet"):
        try:
            info[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            info[pkg] = None
    return info


_BLAS_SYMBOLS = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                 ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
                 ("openblas_get_num_threads", "openblas_set_num_threads"))


def _blas_threads(n: int | None) -> tuple[int | None, object]:
    """Set the OpenBLAS thread count of this process (numpy's bundled OpenBLAS).

    Returns (previous count, setter) or (None, None) where the library is not found.
    The skin's matrix products are tiny; a second BLAS thread only burns the other core.
    """
    import ctypes

    try:
        with open("/proc/self/maps") as f:
            libs = sorted({ln.split()[-1] for ln in f if "openblas" in ln.lower()
                           and ln.split()[-1].startswith("/")})
    except OSError:
        return None, None
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, set_ in _BLAS_SYMBOLS:
            if hasattr(lib, get) and hasattr(lib, set_):
                prev = int(getattr(lib, get)())
                setter = getattr(lib, set_)
                if n is not None:
                    setter(ctypes.c_int(n))     # void openblas_set_num_threads(int)
                return prev, setter
    return None, None


def _idlest_cpu(cpus: set[int], window_s: float = 0.2) -> int:
    """The CPU of ``cpus`` with the most idle time over ``window_s`` (/proc/stat).

    On a shared machine every benchmark pinning itself to the lowest CPU would pile
    onto one core while the other idles; the lowest CPU where /proc/stat is missing.
    """
    def idle() -> dict[int, int]:
        out = {}
        with open("/proc/stat") as f:
            for line in f:
                name, *vals = line.split()
                if name.startswith("cpu") and name[3:].isdigit():
                    out[int(name[3:])] = int(vals[3]) + int(vals[4])   # idle + iowait
        return out

    try:
        before = idle()
        time.sleep(window_s)
        after = idle()
    except (OSError, ValueError, IndexError):
        return min(cpus)
    return max(sorted(cpus), key=lambda c: after.get(c, 0) - before.get(c, 0))


def _one_core() -> tuple[set[int] | None, int | None]:
    """Pin this process to one CPU, the idlest (the benchmark is single-threaded by design)."""
    if not hasattr(os, "sched_getaffinity"):
        return None, None
    old = os.sched_getaffinity(0)
    cpu = _idlest_cpu(old)
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError:
        return None, None
    return old, cpu


def bench_grid(skin: SkinConfig, repeats: int, duration_s: float, seed: int = 0,
               dt: float = 1e-3) -> dict[str, Any]:
    world = GripperWorld(skin=skin, dt=dt, seed=seed)
    runs = []
    try:
        # warm-up: loads (or compiles) the kernels, outside the timing
        scripted_lift(world=world, duration_s=min(duration_s, 0.3))
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            rec = scripted_lift(world=world, duration_s=duration_s)
            wall = time.perf_counter() - t0
            cpu = time.process_time() - c0
            n = rec.t.size
            runs.append({"wall_s": wall, "cpu_s": cpu, "sim_s": float(rec.t[-1]),
                         "real_time_factor": float(rec.t[-1]) / wall,
                         "real_time_factor_cpu": float(rec.t[-1]) / cpu,
                         "physics_us_per_step": rec.time_physics_s / n * 1e6,
                         "taxel_model_us_per_step": rec.time_skin_s / n * 1e6,
                         "other_us_per_step": (wall - rec.time_physics_s - rec.time_skin_s)
                         / n * 1e6})
    finally:
        world.close()

    def med(key: str) -> float:
        return float(statistics.median(r[key] for r in runs))

    return {"grid": f"{skin.rows}x{skin.cols}", "rows": skin.rows, "cols": skin.cols,
            "pitch_m": skin.pitch_m, "real_time_factor": med("real_time_factor"),
            "real_time_factor_cpu": med("real_time_factor_cpu"),
            "real_time_factor_min": min(r["real_time_factor"] for r in runs),
            "real_time_factor_max": max(r["real_time_factor"] for r in runs),
            "step_us": {"physics": med("physics_us_per_step"),
                        "taxel_model": med("taxel_model_us_per_step"),
                        "other": med("other_us_per_step"),
                        "total": 1e6 * dt / med("real_time_factor"),
                        # the per-stage split under the names of issue 13 (the same
                        # medians: skin = taxel_model, recording = other)
                        "skin": med("taxel_model_us_per_step"),
                        "recording": med("other_us_per_step")},
            "runs": runs}


def bench_sim(repeats: int = 5, duration_s: float = T_END, seed: int = 0,
              pin: bool = True) -> dict[str, Any]:
    """Real-time factor of the scripted lift at 1 kHz, default grid and 29 x 29."""
    import numpy as np

    np.zeros((2, 2)) @ np.zeros((2, 2))     # make sure BLAS is loaded
    old, cpu = _one_core() if pin else (None, None)
    blas_prev, blas_set = _blas_threads(1 if pin else None)
    load_before = os.getloadavg() if hasattr(os, "getloadavg") else None
    try:
        default = bench_grid(SkinConfig(), repeats, duration_s, seed)
        big = bench_grid(SkinConfig(rows=29, cols=29), repeats, duration_s, seed)
    finally:
        if old is not None:
            os.sched_setaffinity(0, old)
        if pin and blas_set is not None and blas_prev is not None:
            _blas_threads(blas_prev)
    load_after = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"bench": "sim", "dt": 1e-3, "duration_s": duration_s, "repeats": repeats,
            "statistic": "median over repeats",
            "note": "real_time_factor: simulated s per wall-clock s of the whole scripted lift "
                    "(physics, taxel model, recording); *_cpu: per CPU second of this "
                    "process (excludes time the shared machine gave to other processes)",
            "real_time_factor": default["real_time_factor"],
            "real_time_factor_29x29": big["real_time_factor"],
            "real_time_factor_cpu": default["real_time_factor_cpu"],
            "real_time_factor_cpu_29x29": big["real_time_factor_cpu"],
            "default_grid": default["grid"], "targets": TARGETS,
            "skin_target_us": SKIN_TARGET_US,
            "meets_targets": bool(default["real_time_factor"] >= TARGETS["default"]
                                  and big["real_time_factor"] >= TARGETS["29x29"]
                                  and default["step_us"]["skin"] <= SKIN_TARGET_US),
            "stage_us": {g["grid"]: {k: g["step_us"][k] for k in ("physics", "skin",
                                                                  "recording", "total")}
                         for g in (default, big)},
            "grids": [default, big], "pinned_cpu": cpu,
            "blas_threads": 1 if (pin and blas_set is not None) else blas_prev,
            "load_average_before": load_before, "load_average_after": load_after,
            "machine": machine_info()}
