"""``dexgrip bench graph`` and ``dexgrip bench starts``."""

from __future__ import annotations

import argparse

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
    res = bench_starts(starts=args.starts, ticks=args.ticks)
    su = res["startup_s"]
    lines = [f"bench starts: {res['starts']} multi-process starts to {res['ticks']} ticks: "
             f"{res['hangs']} hang(s); start-up median {su['median'] or float('nan'):.1f} s, "
             f"max {su['max'] or float('nan'):.1f} s"]
    lines += [f"  start {f['start']}: {f['error']}" for f in res["failures"]]
    emit(args, res, "\n".join(lines))
    return 0 if res["hangs"] == 0 else 1


def register_commands(sub) -> None:
    """Add ``dexgrip launch``: the launcher brings the graph up."""
    from dexgrip_ros.launch import register_command

    register_command(sub)


def register_benches(subparsers) -> None:
    """Add ``graph`` and ``starts`` to ``dexgrip bench``."""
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
    p = subparsers.add_parser("starts", help="soak: consecutive multi-process starts, "
                                             "hangs counted")
    p.add_argument("--starts", type=int, default=100, help="starts (default 100)")
    p.add_argument("--ticks", type=int, default=5, help="ticks run after each start (default 5)")
    add_output_args(p, plot=False)
    p.set_defaults(func=_bench_starts)
