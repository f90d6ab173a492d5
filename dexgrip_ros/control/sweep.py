"""The phase controller's tuning spread, in process: ``python -m dexgrip_ros.control.sweep``.

Lifts a small spread of objects (mu 0.2-1.2, mass 0.05-1.0 kg, taper +-20 deg, a
COM offset) with :func:`dexgrip_ros.control.closedloop.run_lift`, each in two
friction conditions -- ``stand-in`` (the friction hook returns the true mu: what a
perfect in-grasp estimator would give) and ``prior`` (no estimate, no memory) -- plus
a learning pair (the same material twice, the second from the first's memory), and
prints one line per lift and the JSON summary (docs/CONTROL.md quotes it).
One process; ``nice -n 10`` it on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from dexgrip_ros.control.api import RELEASED, LiftGoal, MemoryPrior
from dexgrip_ros.control.closedloop import run_lift, stand_in_friction
from dexgrip_ros.control.phase import PhaseController
from dexgrip_ros.control.scoring import score
from dexgrip_ros.core.materials import Material
from dexgrip_ros.core.objects import ObjectSpec

#: (name, mu, mass kg, taper deg, COM offset x m)
SPREAD = (
    ("slippery-light", 0.2, 0.1, 0.0, 0.0),
    ("slippery", 0.3, 0.5, 0.0, 0.0),
    ("silk", 0.35, 0.3, 0.0, 0.0),
    ("plastic", 0.6, 0.2, 0.0, 0.0),
    ("plastic-heavy", 0.6, 1.0, 0.0, 0.0),
    ("rubber-light", 1.2, 0.05, 0.0, 0.0),
    ("grippy", 1.0, 0.5, 0.0, 0.0),
    ("taper+20", 0.8, 0.2, 20.0, 0.0),
    ("taper-20", 0.5, 0.2, -20.0, 0.0),
    ("com-offset", 0.7, 0.3, 0.0, 0.015),
)


def spec_of(name: str, mu: float, mass: float, taper: float, com_x: float) -> ObjectSpec:
    return ObjectSpec(material=Material.uniform(mu, name, 1050.0), mass_kg=mass,
                      surface_angle_deg=taper, com_offset_m=(com_x, 0.0, 0.0),
                      visual_id=name, name=name).validate()


def one(spec: ObjectSpec, goal: LiftGoal, friction: str, prior: MemoryPrior | None = None,
        seed: int = 0) -> dict:
    hook = stand_in_friction(spec) if friction == "stand-in" else friction == "estimator"
    t0 = time.perf_counter()
    res = run_lift(PhaseController(), spec, goal, prior, friction=hook, seed=seed)
    s = score(res.trace)
    m = res.report.metrics
    return {"object": spec.name, "friction": friction, "outcome": res.report.outcome,
            "reason": res.report.reason, **{k: s[k] for k in (
                "lifted", "dropped", "released", "slip_events", "max_slip_fraction",
                "hold_safety_margin", "peak_grip_force_n", "time_to_liftoff_s")},
            "liftoff_error_s": (res.report.time_to_liftoff_s - s["time_to_liftoff_s"])
            if s["time_to_liftoff_s"] is not None else None,
            "corrections": m["slip_corrections"], "hold_corrections": m["slip_corrections_hold"],
            "probe_slips": m["probe_slips"], "bursts": m["bursts"],
            "memory": res.report.memory, "wall_s": time.perf_counter() - t0,
            "sim_s": float(res.trace.t[-1]) if len(res.trace) else 0.0}


def summary(rows: list[dict]) -> dict:
    out = {}
    for fr in sorted({r["friction"] for r in rows}):
        rs = [r for r in rows if r["friction"] == fr]
        margins = [r["hold_safety_margin"] for r in rs if r["hold_safety_margin"] is not None]
        out[fr] = {"lifts": len(rs), "success": sum(r["outcome"] == RELEASED and r["released"]
                                                     for r in rs),
                   "drops": sum(r["dropped"] for r in rs),
                   "median_hold_margin": float(np.median(margins)) if margins else None,
                   "slip_events": sum(r["slip_events"] for r in rs),
                   "hold_corrections": sum(r["hold_corrections"] for r in rs),
                   "false_liftoffs": sum(r["outcome"] == RELEASED and not r["lifted"]
                                         for r in rs),
                   "missed_liftoffs": sum(r["lifted"] and r["outcome"] != RELEASED
                                          and not r["dropped"] for r in rs),
                   "median_liftoff_error_s": float(np.median(
                       [r["liftoff_error_s"] for r in rs if r["liftoff_error_s"] is not None]
                       or [np.nan]))}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hold", type=float, default=2.0, help="hold duration (s)")
    ap.add_argument("--only", default="", help="comma-separated object names")
    ap.add_argument("--friction", default="stand-in,prior",
                    help="comma-separated: stand-in (true mu), prior (none), estimator "
                         "(estimation.grasp's GraspFrictionEstimator)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    goal = LiftGoal(target_height_m=0.02, hold_duration_s=a.hold, destination_m=(0.02, 0.0))
    names = set(filter(None, a.only.split(",")))
    rows = []
    for name, mu, mass, taper, com in SPREAD:
        if names and name not in names:
            continue
        spec = spec_of(name, mu, mass, taper, com)
        for fr in a.friction.split(","):
            r = one(spec, goal, fr)
            rows.append(r)
            print(f"{name:15s} {fr:8s} {r['outcome']:10s} lifted {r['lifted']!s:5} drop "
                  f"{r['dropped']!s:5} margin {r['hold_safety_margin'] or float('nan'):6.2f} "
                  f"slips {r['slip_events']:2d} corr {r['corrections']} "
                  f"hold {r['hold_corrections']}"
                  f" peak {r['peak_grip_force_n']:5.1f} N t_lift {r['time_to_liftoff_s'] or 0:.2f}"
                  f" s wall {r['wall_s']:.1f} s {r['reason']}", file=sys.stderr, flush=True)
    learn = []
    if not names:
        for name, mu, mass in (("silk", 0.35, 0.3), ("slippery", 0.3, 0.5)):
            spec = spec_of(name, mu, mass, 0.0, 0.0)
            first = one(spec, goal, "prior")
            mem = first["memory"] or {}
            prior = MemoryPrior(density_kg_m3=mem.get("density_kg_m3"),
                                force_ratio=mem.get("force_ratio"), friction=mem.get("friction"),
                                lift_count=1)
            second = one(spec, goal, "prior", prior, seed=1)
            learn.append({"object": name, "first": first, "second": second})
            print(f"learning {name}: slips {first['slip_events']} -> {second['slip_events']}, "
                  f"lift-off {first['time_to_liftoff_s']} -> {second['time_to_liftoff_s']} s",
                  file=sys.stderr, flush=True)
    doc = {"summary": summary(rows), "results": rows, "learning": learn}
    if a.json:
        print(json.dumps(doc, indent=1, default=float))
    else:
        print(json.dumps(doc["summary"], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
