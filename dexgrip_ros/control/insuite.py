"""An object suite in process (no ROS): ``python -m dexgrip_ros.control.insuite FILE``.

The in-process twin of ``dexgrip suite`` for iterating on a controller: the same
objects, order, seeds (``seed + run index``, runs = objects x controllers), goal and
scoring (:func:`dexgrip_ros.control.scoring.score`), the loop of
:func:`dexgrip_ros.control.closedloop.run_lift` with the committed estimators, and a
memory (a temporary SQLite :class:`~dexgrip_ros.memory.MemoryStore`) that is read
before and updated after every lift of our controller the way controller_node does
(:func:`prior_from_store`, :func:`remember`). Prints one line per lift and the
summary of :func:`dexgrip_ros.control.suite.summarise`; ``--json`` the rows too.
One process; ``nice -n 10`` it on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from dexgrip_ros.control.api import LiftGoal, MemoryPrior
from dexgrip_ros.control.baselines import truth_of
from dexgrip_ros.control.closedloop import LoopConfig, percept_of, run_lift
from dexgrip_ros.control.faultstudy import prior_from_store, remember
from dexgrip_ros.control.registry import make_controller
from dexgrip_ros.control.scoring import score
from dexgrip_ros.control.suite import ROW_KEYS, load_suite, summarise, summary_table
from dexgrip_ros.memory import MemoryStore
from dexgrip_ros.sim.skin import SkinConfig
from dexgrip_ros.sim.world import GripperWorld


def _num(x):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x


@contextmanager
def loop_session(seed: int = 0):
    """One world and one empty memory for lifts in a row, as a graph keeps them.

    sim_node's world (its skin's sensor noise and physics step as the loop's
    :class:`LoopConfig`, seeded with ``seed``) and memory_node's SQLite store, in a
    temporary directory: yields ``(store, world)``, closes both.
    """
    cfg = LoopConfig()
    with tempfile.TemporaryDirectory() as tmp:
        store = MemoryStore(Path(tmp) / "memory.sqlite3")
        try:
            world = GripperWorld(skin=SkinConfig(noise_n=cfg.sensor_noise_n), dt=cfg.dt,
                                 seed=seed)
            try:
                yield store, world
            finally:
                world.close()
        finally:
            store.close()


def run_suite(path: str | Path, controllers: list[str], goal: LiftGoal | None = None,
              seed: int = 0, limit: int | None = None, only: list[str] | None = None,
              verbose: bool = True, keep: dict | None = None, faults=None) -> dict:
    """Every object of the suite by every controller; rows and summary (``dexgrip suite``).

    ``keep``: a dict that receives each lift's LoopResult by (object, controller).
    ``faults``: a :class:`~dexgrip_ros.faults.FaultSpec` (``dexgrip suite --faults
    --in-process``, control/faultstudy.py): its stale memory seeded first, its faults
    applied in the loop, its ``phase`` constants given to our controller.
    """
    name, objects = load_suite(path)
    if limit:
        objects = objects[:limit]
    goal = (goal or LiftGoal()).validate()
    runs = [(o, c) for o in objects for c in controllers]
    rows = []
    with loop_session(seed) as (store, world):
        params = None
        if faults is not None:
            faults.seed_memory(store)
            params = faults.phase_params()
        for i, (obj, ctl) in enumerate(runs):
            if only and obj.name not in only:
                continue
            truth = truth_of(obj.spec) if ctl != "phase" else None
            controller = make_controller(ctl, truth, params if ctl == "phase" else None)
            cfg = LoopConfig(recognize_material=not obj.unknown)
            pc = percept_of(obj.spec, world.reset(obj.spec), cfg.recognize_material)
            if faults is not None:
                pc = faults.percept(pc)         # what memory is asked for (as the graph)
            prior = prior_from_store(store, pc) if ctl == "phase" else MemoryPrior()
            t0 = time.perf_counter()
            res = run_lift(controller, obj.spec, goal, prior, seed=seed + i, config=cfg,
                           world=world, faults=faults)
            s = score(res.trace)
            if ctl == "phase":
                remember(store, res.report)
            m = res.report.metrics
            row = {"object": obj.name, "controller": ctl, "outcome": res.report.outcome,
                   "reason": res.report.reason,
                   **{k: _num(s.get(k)) for k in ROW_KEYS},
                   "corrections": m.get("slip_corrections"),
                   "hold_corrections": m.get("slip_corrections_hold"),
                   "probe_slips": m.get("probe_slips"),
                   "friction": [_num(f) for f in res.report.friction],
                   "mu_estimate": m.get("mu_estimate"),
                   "wall_s": time.perf_counter() - t0}
            rows.append(row)
            if keep is not None:
                keep[(obj.name, ctl)] = res
            if verbose:
                hm = row["hold_safety_margin"]
                print(f"{i:3d} {ctl:<10} {obj.name:<24} {row['outcome']:<10} "
                      f"lifted={int(bool(row['lifted']))} drop={int(bool(row['dropped']))} "
                      f"rel={int(bool(row['released']))} margin="
                      f"{'-' if hm is None else format(hm, '.2f')} "
                      f"peak={row['peak_grip_force_n']:.1f} probes={row['probe_slips']} "
                      f"{row['reason']}", file=sys.stderr, flush=True)
    return {"suite": name, "file": str(path), "objects": len(objects),
            "controllers": controllers, "results": rows, "summary": summarise(rows)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dexgrip_ros.control.insuite",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("file", nargs="?", default="config/suites/standard.yaml")
    ap.add_argument("--controllers", default="phase")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--only", default=None, help="comma-separated object names")
    ap.add_argument("--json", action="store_true",
                    help="print every row and the summary as JSON on stdout (the table on stderr)")
    args = ap.parse_args(argv)
    ctls = [c.strip() for c in args.controllers.split(",") if c.strip()]
    only = [o.strip() for o in args.only.split(",")] if args.only else None
    out = run_suite(args.file, ctls, seed=args.seed, limit=args.limit, only=only)
    # with --json, stdout is the JSON alone (for jq and scripts); the table goes to stderr
    print(summary_table(out["summary"]), file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(out, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
