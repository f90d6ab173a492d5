"""``dexgrip lift``, ``suite``, ``bench loop`` and ``bench floor``: the closed loop.

Each brings up the node graph through :mod:`dexgrip_ros.liftgraph`.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

from dexgrip_ros.cliutil import add_output_args, emit, plot_path
from dexgrip_ros.errors import SpecError, UserError

DEFAULT_SUITE = Path(__file__).resolve().parents[2] / "config" / "suites" / "standard.yaml"


def _finite(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise UserError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise UserError(f"{what} must be finite, got {text!r}")
    return v


def _vec3(text: str, what: str) -> list[float]:
    parts = [p for p in text.replace(",", " ").split() if p]
    if len(parts) != 3:
        raise UserError(f"{what} must be three numbers X,Y,Z (m), got {text!r}")
    return [_finite(p, what) for p in parts]


def _object_from_args(args: argparse.Namespace):
    from dexgrip_ros.control.suite import object_from_dict

    d: dict = {"name": "object", "material": args.material, "unknown": bool(args.unknown)}
    if args.mu is not None:
        d["mu"] = _finite(args.mu, "--mu")
    if args.mu_finger is not None:
        d["mu_finger"] = _finite(args.mu_finger, "--mu-finger")
    if args.mass is not None:
        d["mass_kg"] = _finite(args.mass, "--mass")
    if args.taper_deg is not None:
        d["taper_deg"] = _finite(args.taper_deg, "--taper-deg")
    if args.com_offset is not None:
        d["com_offset_m"] = _vec3(args.com_offset, "--com-offset")
    if args.material_finger is not None:
        d["material_finger"] = args.material_finger
    try:
        return object_from_dict(d)
    except SpecError as exc:
        raise UserError(str(exc)) from None


def _goal(args: argparse.Namespace):
    from dexgrip_ros.control.api import LiftGoal

    return LiftGoal(target_height_m=_finite(args.height, "--height"),
                    hold_duration_s=_finite(args.hold, "--hold")).validate()


def _graph_options(args: argparse.Namespace, **kw):
    from dexgrip_ros.liftgraph import GraphOptions

    if not 0 <= args.seed < 2**31:
        raise UserError(f"--seed must be in [0, 2^31), got {args.seed}")
    memory = getattr(args, "memory", None)
    if memory is not None and memory.exists() and memory.is_dir():
        raise UserError(f"--memory {memory} is a directory, not a database file")
    if memory is not None and not memory.parent.exists():
        raise UserError(f"--memory: directory {memory.parent} does not exist")
    record = getattr(args, "record", None)
    if record is not None and record.exists():
        raise UserError(f"--record {record} already exists (a bag needs a new directory)")
    return GraphOptions(processes=args.processes, seed=args.seed, memory=memory,
                        record=record, **kw)


def lift_json(result, spec) -> dict:
    """``dexgrip lift --json``: the score's keys at the top level, then the controller's view."""
    from dexgrip_ros.control.scoring import SCORE_KEYS

    s = dict(result.score)
    out = {k: s.pop(k, None) for k in SCORE_KEYS}
    r = result.report
    out["outcome"], out["reason"] = r.outcome, r.reason
    out["controller"] = {"name": r.metrics.get("controller"), "outcome": r.outcome,
                         "reason": r.reason, "lifted": r.lifted, "released": r.released,
                         "slip_events": r.slip_events, "peak_grip_force_n": r.peak_grip_force_n,
                         "time_to_liftoff_s": _none(r.time_to_liftoff_s),
                         "estimated_weight_n": _none(r.estimated_weight_n),
                         "friction": [_none(f) for f in r.friction], "phases": r.phases,
                         "metrics": {k: v for k, v in r.metrics.items() if k != "wall_s"}}
    s.pop("controller", None)
    out.update(s)
    out["ticks"] = result.ticks
    return out


def _none(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _lift(args: argparse.Namespace) -> int:
    from dexgrip_ros.liftgraph import LiftGraph

    obj = _object_from_args(args)
    goal = _goal(args)
    path = plot_path(args)
    opts = _graph_options(args, sensing=path is not None, controller=args.controller)
    with LiftGraph(opts) as graph:
        truth = _truth(obj.spec) if args.controller != "phase" else None
        result = graph.lift(obj.spec, args.controller, goal, seed=args.seed, truth=truth,
                            unknown=obj.unknown)
    out = lift_json(result, obj.spec)
    if path:
        from dexgrip_ros.control.plot import plot_lift

        plot_lift(result, obj.spec, path)
    text = lift_text(out, obj, args.controller)
    if path:
        text += f"\nfigure: {path}"
    emit(args, out, text)
    return 0 if out["released"] and not out["dropped"] else 1


def lift_text(out: dict, obj, controller: str) -> str:
    """A short human summary of one lift."""
    spec = obj.spec
    mats = spec.face_materials
    mu = out.get("mu_estimate") or {}
    est = ", ".join(f"{d} {v:.2f}" for d, v in mu.items() if v is not None) or "none"

    def fmt(x, f=".2f"):
        return "-" if x is None else format(x, f)

    verdict = ("released" if out["released"] else "DROPPED" if out["dropped"]
               else "not lifted" if not out["lifted"] else "not released")
    return "\n".join([
        f"lift ({controller}): {spec.name}, {mats['thumb'].name}"
        + (f"/{mats['finger'].name}" if mats['finger'].name != mats['thumb'].name else "")
        + f" mu {mats['thumb'].mu_static:.2f}/{mats['finger'].mu_static:.2f}, "
        f"{spec.mass * 1e3:.0f} g, taper {spec.surface_angle_deg:g} deg"
        + (", material unknown to vision" if obj.unknown else ""),
        f"  {verdict}: outcome {out['outcome']}" + (f" ({out['reason']})" if out['reason'] else ""),
        f"  lift-off after {fmt(out['time_to_liftoff_s'])} s, peak grip "
        f"{fmt(out['peak_grip_force_n'], '.1f')} N, hold safety margin "
        f"{fmt(out['hold_safety_margin'])}, slip events {out['slip_events']}, max slipping "
        f"share {fmt(out['max_slip_fraction'])}",
        f"  friction estimated {est} (true {mats['thumb'].mu_static:.2f}/"
        f"{mats['finger'].mu_static:.2f})",
        "  phases: " + " > ".join(p["name"] for p in (out.get("phases") or []))])


def _truth(spec):
    from dexgrip_ros.control.baselines import truth_of

    return truth_of(spec)


def _suite(args: argparse.Namespace) -> int:
    from dexgrip_ros.cliutil import progress
    from dexgrip_ros.control.registry import CONTROLLERS
    from dexgrip_ros.control.suite import load_suite, summarise, summary_table
    from dexgrip_ros.liftgraph import LiftGraph

    name, objects = load_suite(args.file)
    if args.faults is not None:
        return _suite_faults(args, name, objects)
    if args.in_process:
        raise UserError("--in-process runs a fault study: it needs --faults FILE")
    controllers = [c.strip() for c in (args.controllers or ",".join(CONTROLLERS)).split(",")
                   if c.strip()]
    bad = [c for c in controllers if c not in CONTROLLERS]
    if bad or not controllers:
        raise UserError(f"--controllers: unknown {', '.join(bad) or '(none)'} "
                        f"(known: {', '.join(CONTROLLERS)})")
    if args.limit is not None:
        if args.limit < 1:
            raise UserError(f"--limit must be >= 1, got {args.limit}")
        objects = objects[:args.limit]
    goal = _goal(args)
    path = plot_path(args)
    results = []
    runs = [(o, c) for o in objects for c in controllers]
    with LiftGraph(_graph_options(args, controller=controllers[0])) as graph:
        bar = progress(runs, total=len(runs), desc=f"suite {name}")
        for i, (obj, ctl) in enumerate(bar):
            truth = _truth(obj.spec) if ctl != "phase" else None   # baselines only
            res = graph.lift(obj.spec, ctl, goal, seed=args.seed + i, truth=truth,
                             unknown=obj.unknown)
            row = lift_json(res, obj.spec)
            row.pop("phases", None)
            row["controller_report"] = row.pop("controller")
            row.pop("object", None)                 # the spec, below
            results.append({"object": obj.name, "controller": ctl, **row,
                            "spec": obj.spec.to_dict(), "unknown": obj.unknown})
    summary = summarise(results)
    out = {"suite": name, "file": str(args.file), "objects": len(objects),
           "controllers": controllers, "results": results, "summary": summary}
    if path:
        from dexgrip_ros.control.plot import plot_suite

        plot_suite(out, path)
    text = f"suite {name}: {len(objects)} objects x {len(controllers)} controllers\n" \
        + summary_table(summary)
    drops = [f"{r['object']} ({r['controller']})" for r in results if r["dropped"]]
    if drops:
        text += "\ndropped: " + ", ".join(drops)
    if path:
        text += f"\nfigure: {path}"
    emit(args, out, text)
    return 0


def _suite_faults(args: argparse.Namespace, name: str, objects) -> int:
    """``dexgrip suite --faults``: the suite once per fault condition (phase controller)."""
    from dexgrip_ros.control import faultstudy as fs
    from dexgrip_ros.faults import load_faults

    if args.controllers not in (None, "phase"):
        raise UserError("--faults runs the phase controller only (--controllers phase)")
    if args.memory is not None:
        raise UserError("--faults starts every condition from its own memory (no --memory)")
    conditions = load_faults(args.faults)
    fs.check_conditions(conditions)
    if args.limit is not None and args.limit < 1:
        raise UserError(f"--limit must be >= 1, got {args.limit}")
    if not 1 <= args.jobs <= 64:
        raise UserError(f"--jobs must be in [1, 64], got {args.jobs}")
    if not 0 <= args.seed < 2**31:
        raise UserError(f"--seed must be in [0, 2^31), got {args.seed}")
    goal = _goal(args)
    goal_kw = {"target_height_m": goal.target_height_m, "hold_duration_s": goal.hold_duration_s}
    path = plot_path(args)
    n = min(len(objects), args.limit or len(objects))
    t0 = time.monotonic()
    load0 = os.getloadavg()
    if args.in_process:
        rows = fs.run_in_process(conditions, args.file, limit=args.limit, goal_kw=goal_kw,
                                 seed=args.seed, jobs=args.jobs)
    else:
        from dexgrip_ros.cliutil import progress
        from dexgrip_ros.liftgraph import LiftGraph

        rows = []
        runs = [(c, i, o) for c in conditions for i, o in enumerate(objects[:n])]
        bar = iter(progress(runs, total=len(runs), desc=f"suite {name} x faults"))
        for cond in conditions:
            with LiftGraph(_graph_options(args, controller="phase", faults=cond)) as graph:
                for i, obj in enumerate(objects[:n]):
                    next(bar, None)
                    res = graph.lift(obj.spec, "phase", goal, seed=args.seed + i,
                                     unknown=obj.unknown)
                    r = res.report
                    rows.append(fs.row_of(cond.name, obj.name, res.score, r.outcome, r.reason))
    summary = fs.summarise_conditions(rows)
    ranking = fs.sensitivity(summary)
    out = {"suite": name, "file": str(args.file), "faults": str(args.faults), "objects": n,
           "mode": "in-process" if args.in_process else
           ("processes" if args.processes else "composed"),
           "conditions": {c.name: c.describe() for c in conditions}, "summary": summary,
           "sensitivity": ranking, "results": rows, "wall_s": time.monotonic() - t0,
           "load_average": [load0, os.getloadavg()]}
    if path:
        fs.plot_study(summary, path, f"suite {name} ({n} objects) per fault condition")
    text = (f"suite {name}: {n} objects x {len(conditions)} fault conditions "
            f"({out['mode']})\n" + fs.study_table(summary))
    if ranking:
        text += "\nmost sensitive: " + ", ".join(
            f"{e['constant']} (-{e['success_lost']} success, {e['drops']} drops, margin "
            f"{e['margin_change'] or 0:+.2f})" for e in ranking[:5])
    if path:
        text += f"\nfigure: {path}"
    emit(args, out, text)
    return 0


def _mode_lines(mode: str, r: dict) -> list[str]:
    """One mode's figures of ``bench loop`` / ``bench floor`` (the same JSON per mode)."""
    e = r["latency_ms"]
    return [f"  {mode:>9}: taxels -> GripCommand median {e['median']:.2f} ms, p99 "
            f"{e['p99']:.2f} ms; tick median {r['tick_ms']['median']:.2f} ms, p99 "
            f"{r['tick_ms']['p99']:.2f} ms; real-time factor {r['real_time_factor']:.2f}",
            "             per hop (median ms): " + ", ".join(
                f"{k} {v['median']:.2f}" for k, v in r["hops_ms"].items()),
            "             CPU ms per tick: " + ", ".join(
                f"{k} {v:.2f}" for k, v in r["cpu_ms_per_tick"].items())]


def _bench_loop(args: argparse.Namespace) -> int:
    from dexgrip_ros.control.loopbench import bench_loop

    modes = ("composed", "processes") if args.mode == "both" else (args.mode,)
    if not 1 <= args.lifts <= 20:
        raise UserError(f"--lifts must be in [1, 20], got {args.lifts}")
    res = bench_loop(modes=modes, lifts=args.lifts, controller=args.controller,
                     observer=args.observer)
    lines = [f"bench loop: {res['lifts']} lift(s) per mode, controller {res['controller']}, "
             f"observer {res['observer']}, load average {res['load_average'][0]:.2f}"]
    for m in modes:
        lines += _mode_lines(m, res[m])
    top = res[modes[-1]]
    res["latency_ms"] = top["latency_ms"]
    res["real_time_factor"] = res[modes[0]]["real_time_factor"]
    emit(args, res, "\n".join(lines))
    return 0


def _bench_floor(args: argparse.Namespace) -> int:
    from dexgrip_ros.control.floorbench import bench_floor, parse_burn

    modes = {"both": ("composed", "processes"), "all": ("composed", "split", "processes")
             }.get(args.mode, (args.mode,))
    burn = parse_burn(args.burn)
    res = bench_floor(modes=modes, ticks=args.ticks, warmup=args.warmup, burn_ms=burn,
                      samples=args.samples, observer=args.observer)
    lines = [f"bench floor: relays with no computation, {res['ticks']} ticks after "
             f"{res['warmup']}, observer {res['observer']}, burn {burn or 'none'}, TaxelArray "
             f"{res['message_bytes']['taxels']} bytes, load average "
             f"{res['load_average'][0]:.2f}"]
    for m in modes:
        r = res[m]
        lines += _mode_lines(m, r)
        if not r["chain"]["every_command_answers_its_tick"]:
            lines.append(f"             chain incomplete: {r['chain']['messages']}")
    emit(args, res, "\n".join(lines))
    return 0 if all(res[m]["chain"]["every_command_answers_its_tick"] for m in modes) else 1


def _add_graph_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--processes", action="store_true",
                   help="one process per node (default: every node in this process on one "
                        "executor)")
    p.add_argument("--seed", type=int, default=0, help="noise seed of the graph and scene")
    p.add_argument("--height", default="0.02", help="lift height (m, default 0.02)")
    p.add_argument("--hold", default="2.0", help="hold time (s, default 2)")
    p.add_argument("--memory", type=Path, default=None,
                   help="memory database (SQLite; default: a fresh temporary one)")


def register_commands(sub) -> None:
    """Add ``dexgrip lift`` and ``dexgrip suite``."""
    from dexgrip_ros.control.registry import CONTROLLERS

    p = sub.add_parser("lift", help="one closed-loop lift through the node graph",
                       description="Bring up memory, sim (lockstep), afferent, estimator and "
                       "controller nodes, reset the scene to one object, lift it with the "
                       "controller (Lift action), score the lift from the simulator's truth. "
                       "Exit code 0 when the object was lifted and released without a drop.")
    p.add_argument("--material", default="plastic",
                   help="object material (config/materials.yaml; default plastic)")
    p.add_argument("--material-finger", default=None,
                   help="material of the finger's face when it differs")
    p.add_argument("--mu", default=None,
                   help="friction instead of the material's (both faces, unless "
                        "--material-finger names another material)")
    p.add_argument("--mu-finger", default=None,
                   help="friction of the finger's face instead of its material's")
    p.add_argument("--mass", default=None, help="mass (kg; default 0.2)")
    p.add_argument("--taper-deg", default=None, help="surface angle of the grip faces (deg)")
    p.add_argument("--com-offset", default=None,
                   help="centre-of-mass offset X,Y,Z from the geometric centre (m)")
    p.add_argument("--unknown", action="store_true",
                   help="vision does not recognise the material")
    p.add_argument("--controller", choices=CONTROLLERS, default="phase",
                   help="who lifts (default phase, ours; the others are the baselines)")
    p.add_argument("--record", type=Path, default=None,
                   help="record every topic to this new bag directory")
    _add_graph_args(p)
    add_output_args(p)
    p.set_defaults(func=_lift)

    p = sub.add_parser("suite", help="lift every object of a suite with our controller and "
                                     "the baselines",
                       description="One graph brought up once; every object of the suite file "
                       "lifted in turn (scene reset between lifts) by each controller; a "
                       "summary per controller (success, drops, median hold safety margin, "
                       "peak grip, slip events, time to lift-off).")
    p.add_argument("file", type=Path, nargs="?", default=DEFAULT_SUITE,
                   help="suite YAML (default config/suites/standard.yaml)")
    p.add_argument("--controllers", default=None,
                   help=f"comma-separated (default {','.join(CONTROLLERS)}; with --faults: phase)")
    p.add_argument("--limit", type=int, default=None, help="only the first N objects")
    p.add_argument("--faults", type=Path, default=None, metavar="FAULTS.yaml",
                   help="run the suite once per fault condition of this file "
                        "(dexgrip_ros/faults.py, config/faults/; phase controller; a graph "
                        "per condition); one summary row per condition")
    p.add_argument("--in-process", action="store_true",
                   help="with --faults: run the study in process (control/closedloop.py, "
                        "the same faults applied the same way; fast) instead of the graph")
    p.add_argument("--jobs", type=int, default=1,
                   help="with --in-process: conditions run in parallel processes (default 1)")
    _add_graph_args(p)
    add_output_args(p)
    p.set_defaults(func=_suite)


def register_benches(subparsers) -> None:
    """Add ``loop`` and ``floor`` to ``dexgrip bench``."""
    from dexgrip_ros.cliutil import bounded
    from dexgrip_ros.control.loopbench import OBSERVERS
    from dexgrip_ros.control.registry import CONTROLLERS

    p = subparsers.add_parser("loop", help="the closed loop's latency (taxels -> GripCommand), "
                                           "real-time factor and CPU per node")
    p.add_argument("--mode", choices=("both", "composed", "processes"), default="both",
                   help="composed, one process per node, or both (default)")
    p.add_argument("--lifts", type=int, default=1, help="lifts per mode (default 1)")
    p.add_argument("--controller", choices=CONTROLLERS, default="phase",
                   help="controller (default phase)")
    p.add_argument("--observer", choices=OBSERVERS, default="trace",
                   help="trace (default): the nodes stamp their own publications "
                        "(DEXGRIP_TRACE_DIR) and nobody else takes the loop's messages; "
                        "client: the lift client stamps each message as it arrives and "
                        "scores the lift, as 'dexgrip lift' does")
    add_output_args(p, plot=False)
    p.set_defaults(func=_bench_loop)

    p = subparsers.add_parser(
        "floor", help="the loop's latency floor: the lift graph's topology with no computation",
        description="The lift graph's per-tick chain (sim -> afferent -> estimator -> "
        "controller -> sim) rebuilt from relays: the real nodes' names, topics, message "
        "types and sizes, QoS, subscriptions and executor, one process per node (or "
        "split in two processes, or composed), each relay republishing a prebuilt "
        "message as soon as the tick's inputs are in (dexgrip_ros/control/floorbench.py). "
        "Timed and summarised as "
        "'dexgrip bench loop' (latency_ms, hops_ms, tick_ms, real_time_factor, "
        "cpu_ms_per_tick); 'chain' checks every command answered its tick. Exit 1 when "
        "it did not.")
    p.add_argument("--mode", choices=("processes", "split", "composed", "both", "all"),
                   default="processes",
                   help="one process per relay (default); split: sim in one process, "
                        "afferent, estimator and controller in another; composed: all on "
                        "one executor in this process; both: composed and processes; all: "
                        "the three")
    p.add_argument("--ticks", type=bounded(int, 2, 100000), default=500,
                   help="lockstep ticks measured (default 500)")
    p.add_argument("--warmup", type=bounded(int, 0, 100000), default=50,
                   help="ticks run first and left out of the figures (default 50)")
    p.add_argument("--burn", default=None, metavar="NODE=MS,...",
                   help="CPU time (ms per tick, a busy loop) a relay spends before it "
                        "publishes, e.g. sim_node=2.5,afferent_node=1.5 (afferent and "
                        "estimator: half per digit's message); default none")
    p.add_argument("--samples", type=bounded(int, 1, 100), default=10,
                   help="samples per TaxelArray and TaxelGroundTruth (default 10, the real "
                        "lift's: 43 kB; 1: 4.4 kB), to see what the message size costs")
    p.add_argument("--observer", choices=OBSERVERS, default="trace",
                   help="trace (default): the relays stamp their own publications, the "
                        "client takes only GraspState; client: the client stamps arrivals "
                        "(as 'dexgrip bench loop --observer')")
    add_output_args(p, plot=False)
    p.set_defaults(func=_bench_floor)
