"""``dexgrip bench graph`` and ``dexgrip bench starts``."""

from __future__ import annotations

import argparse
from pathlib import Path

from dexgrip_ros.cliutil import add_output_args, emit, plot_path
from dexgrip_ros.errors import UserError


def _bench_graph(args: argparse.Namespace) -> int:
    from dexgrip_ros.graph.bench import MODES, bench_graph, plot_graph_bench

    if not (1 <= args.rounds <= 50):
        raise UserError(f"--rounds must be in [1, 50], got {args.rounds}")
    path = plot_path(args)
    modes = MODES if args.mode == "both" else (args.mode,)
    res = bench_graph(rounds=args.rounds, modes=modes)
    if path:
        plot_graph_bench(res, path)
    if not args.series:
        for m in modes:
            res[m].pop("tick_ms_series")
    lines = [f"bench graph: scripted lockstep lift, {res['ticks_per_lift']} ticks of "
             f"{res['tick_sim_s'] * 1e3:g} ms x {res['rounds']} rounds per mode "
             f"({res['executor']} executor)"]
    for m in modes:
        t = res[m]["tick_ms"]
        lines.append(f"  {m:>9}: per tick median {t['median']:.2f} ms, p99 {t['p99']:.2f} ms, "
                     f"max {t['max']:.2f} ms; real-time factor {res[m]['real_time_factor']:.2f}; "
                     f"CPU {res[m]['cpu_ms_per_tick']:.2f} ms per tick; "
                     f"start-up {min(res[m]['startup_s']):.1f}-{max(res[m]['startup_s']):.1f} s")
    lines.append(f"  same lift every run: {res['identical']} "
                 f"(height {res['outcome']['lift_height_mm']:.2f} mm, spikes "
                 + ", ".join(f"{k} {v}" for k, v in res["outcome"]["spikes"].items()) + ")")
    if path:
        lines.append(f"figure: {path}")
    emit(args, res, "\n".join(lines))
    return 0 if res["identical"] else 1


def _bench_starts(args: argparse.Namespace) -> int:
    from dexgrip_ros.graph.bench import bench_starts

    if not (1 <= args.starts <= 10000):
        raise UserError(f"--starts must be in [1, 10000], got {args.starts}")
    if not (1 <= args.ticks <= 250):
        raise UserError(f"--ticks must be in [1, 250], got {args.ticks}")
    res = bench_starts(starts=args.starts, ticks=args.ticks, graph=args.graph,
                       ready_timeout=args.ready_timeout, log_dir=args.log_dir)
    su, sd, la = res["startup_s"], res["shutdown_s"], res["load_average"]
    what = f"{res['ticks']} ticks"
    if res["graph"] == "lift":
        g = res["goal"]
        what = (f"one Lift goal ({g['target_height_m'] * 1e3:g} mm, hold "
                f"{g['hold_duration_s']:g} s) to its end, at least {res['ticks']} ticks")
    nan = float("nan")
    lines = [f"bench starts ({res['graph']} graph): {res['starts']} multi-process starts to "
             f"{what}: {res['clean']} clean, {res['hangs']} hang(s), {res['failed']} other "
             f"failure(s)",
             f"  start-up median {su['median'] or nan:.1f} s, max {su['max'] or nan:.1f} s; "
             f"shutdown median {sd['median'] or nan:.1f} s, max {sd['max'] or nan:.1f} s; "
             f"load average {la['start'][0]:.2f} at start, {la['end'][0]:.2f} at end"]
    if res.get("outcomes"):
        gt, gs = res["goal_ticks"], res["goal_s"]
        lines.append("  goal outcomes: " + ", ".join(f"{k} {v}" for k, v in
                                                     sorted(res["outcomes"].items()))
                     + f"; {gt['median']:.0f} ticks in {gs['median']:.1f} s median "
                       f"(max {gs['max']:.1f} s)")
    lines += [f"  start {f['start']} ({f['kind']}): {f['error']}" for f in res["failures"]]
    emit(args, res, "\n".join(lines))
    return 0 if res["clean"] == res["starts"] else 1


def _soak(args: argparse.Namespace) -> int:
    import sys

    from dexgrip_ros.graph.soak import plot_soak, run_soak

    path = plot_path(args)
    duration = args.minutes * 60.0 if args.minutes is not None else args.duration
    log = (lambda line: print(line, file=sys.stderr, flush=True)) if args.verbose else None
    res = run_soak(duration, mode="composed" if args.composed else "processes", seed=args.seed,
                   hang_s=args.hang_s, sample_s=args.sample_s, max_lifts=args.max_lifts,
                   driver=args.driver, log=log)
    if path:
        plot_soak(res, path)
    if not args.series:
        res.pop("samples")
        res.pop("lift_records")
    t = res["tick_ms"]
    la = res["load_average"]
    lines = [f"soak ({res['mode']}, {res['driver']}): {res['lifts']} lifts "
             f"({res['lifted']} lifted), {res['ticks']} ticks in {res['elapsed_s'] / 60:.1f} min; "
             f"{res['hangs']} hang(s) (tick > {res['hang_s']:g} s), {res['errors']} error(s)",
             *(["  outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(
                 res["outcomes"].items())) + f"; {res['dropped']} dropped (scorer)"]
               if "outcomes" in res else []),
             f"  tick latency median {t['median']:.2f} ms, p99 {t['p99']:.2f} ms, "
             f"max {t['max']:.1f} ms; load average {la['start'][0]:.2f} at start, "
             f"{la['end'][0]:.2f} at end ({res['cpus']} CPUs)"]
    for name, n in res["nodes"].items():
        if n:
            lines.append(f"  {name:>14}: RSS {n['rss_mb_warm']:.1f} MB after warm-up -> "
                         f"{n['rss_mb_end']:.1f} MB at end ({n['rss_growth_mb']:+.1f} MB, "
                         f"{n['rss_growth_pct']:+.1f} %), max {n['rss_mb_max']:.1f} MB; "
                         f"CPU {n['cpu_pct_mean']:.0f} % mean")
    for e in res["error_events"][:10]:
        lines.append(f"  error in lift {e['lift']}: {e['error']}")
    if path:
        lines.append(f"figure: {path}")
    emit(args, res, "\n".join(lines))
    return 0 if res["hangs"] == 0 and res["errors"] == 0 else 1


def register_commands(sub) -> None:
    """Add ``dexgrip launch`` (the launcher brings the graph up) and ``dexgrip soak``."""
    from dexgrip_ros.cliutil import bounded, seed_arg
    from dexgrip_ros.graph.soak import DRIVERS
    from dexgrip_ros.launch import register_command

    register_command(sub)
    p = sub.add_parser(
        "soak", help="the graph lifting random objects back to back: RSS, CPU, latency, hangs",
        description="Bring up the lockstep graph (sim_node, afferent_node, memory_node) and "
                    "run scripted lifts of random objects back to back for --duration, "
                    "sampling each node's RSS and CPU share; per lift the tick latency "
                    "median and p99; a tick not complete within --hang-s is a hang. With "
                    "--driver closed-loop the whole lift graph (with estimator_node and "
                    "controller_node) runs one Lift goal of the phase controller per object: "
                    "a tick is the time between two GraspStates, a hang a goal aborted on a "
                    "stall (the controller's stall bound is --hang-s), and each lift's "
                    "outcome is counted. Exit 1 on any hang or error.")
    when = p.add_mutually_exclusive_group()
    when.add_argument("--duration", type=bounded(float, 0.0, 7 * 86400.0, lo_open=True),
                      default=1800.0, metavar="SECONDS", help="how long (default 1800 s)")
    when.add_argument("--minutes", type=bounded(float, 0.0, 7 * 1440.0, lo_open=True),
                      default=None, help="how long, in minutes")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--processes", action="store_true",
                     help="one process per node (the default)")
    how.add_argument("--composed", action="store_true",
                     help="every node in this process, on one executor")
    p.add_argument("--driver", choices=DRIVERS, default="scripted",
                   help="who lifts: the lockstep client's scripted open-loop lift (default) "
                        "or closed-loop, the Lift action through controller_node")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the objects (default 0)")
    p.add_argument("--hang-s", type=bounded(float, 0.0, 3600.0, lo_open=True), default=10.0,
                   help="a tick taking longer is a hang (default 10 s)")
    p.add_argument("--sample-s", type=bounded(float, 0.1, 3600.0), default=10.0,
                   help="RSS and CPU sampling period (default 10 s)")
    p.add_argument("--max-lifts", type=bounded(int, 1, 10**9), default=None,
                   help="stop after this many lifts even before --duration")
    p.add_argument("--series", action="store_true",
                   help="include every sample and every lift's record in the JSON")
    p.add_argument("--verbose", action="store_true", help="one line per lift on stderr")
    add_output_args(p)
    p.set_defaults(func=_soak)


def register_benches(subparsers) -> None:
    """Add ``graph`` and ``starts`` to ``dexgrip bench``."""
    from dexgrip_ros.cliutil import bounded
    from dexgrip_ros.graph.bench import STARTS_GRAPHS
    p = subparsers.add_parser("graph", help="tick time of the lockstep lift, composed and "
                                            "as processes")
    p.add_argument("--rounds", type=int, default=3,
                   help="lifts per mode, the modes alternating (default 3)")
    p.add_argument("--mode", choices=("both", "composed", "processes"), default="both",
                   help="run one way only (default both)")
    p.add_argument("--series", action="store_true",
                   help="include every tick's time in the JSON (tick_ms_series)")
    add_output_args(p)
    p.set_defaults(func=_bench_graph)
    p = subparsers.add_parser(
        "starts", help="soak: consecutive multi-process starts, hangs counted",
        description="Start a graph as one process per node again and again, each start "
                    "to a few ticks, then stop every process and check none is left. "
                    "--graph scripted (the default): sim_node, afferent_node, memory_node "
                    "and --ticks ticks of the scripted lockstep lift; --graph lift: the "
                    "whole lift graph (memory, sim in lockstep, afferent, estimator, "
                    "controller nodes) and one short Lift goal of the phase controller "
                    "(5 mm up, no hold) to its end, which must not abort and must run "
                    "at least --ticks ticks. A start that does not come up, tick or end "
                    "in time is a hang; one with a node that exits, needs more than "
                    "SIGINT to stop or leaves a process is a failure. Exit 1 unless "
                    "every start is clean.")
    p.add_argument("--graph", choices=STARTS_GRAPHS, default="scripted",
                   help="which graph to start (default scripted)")
    p.add_argument("--starts", type=int, default=100, help="starts (default 100)")
    p.add_argument("--ticks", type=int, default=5,
                   help="ticks run after each start; lift: the least the goal must "
                        "run (default 5)")
    p.add_argument("--ready-timeout", type=bounded(float, 0.0, 3600.0, lo_open=True),
                   default=None, metavar="SECONDS",
                   help="start-up bound: processes up to peers matched (default 30 s "
                        "scripted, 90 s lift)")
    p.add_argument("--log-dir", type=Path, default=None,
                   help="keep the node logs of each failed start in DIR/start-<i>/")
    add_output_args(p, plot=False)
    p.set_defaults(func=_bench_starts)
