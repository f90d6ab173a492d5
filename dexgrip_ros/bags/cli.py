"""``dexgrip bag info|repair|filter``, ``dexgrip replay`` and ``dexgrip plot``: tools on bags.

Registered as top-level commands through :func:`register_commands` (see
``dexgrip_ros/cli.py``). Bad input (a missing, truncated or non-MCAP bag, an
unknown topic, a type that cannot be decoded or is not installed) is one line
on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dexgrip_ros.cliutil import add_output_args, emit, parse_float_list


def _bag_info(args: argparse.Namespace) -> int:
    from dexgrip_ros.bags.reader import format_info, info

    result = info(args.bag)
    emit(args, result, format_info(result))
    return 0


def _bag_repair(args: argparse.Namespace) -> int:
    from dexgrip_ros.bags.repair import describe, repair

    result = repair(args.bag, compression=args.compression)
    emit(args, result, f"{args.bag}: {describe(result)}")
    return 0


def _bag_filter(args: argparse.Namespace) -> int:
    from dexgrip_ros.bags.convert import filter_bag

    result = filter_bag(args.bag, args.output, args.topics or (), args.exclude or (),
                        args.compression)
    result.pop("metadata", None)
    emit(args, result, f"{args.output}: {result['message_count']} messages on "
                       f"{len(result['topics'])} topics from {args.bag}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from dexgrip_ros.bags.replay import replay

    result = replay(args.bag, rate=args.rate, clock=args.clock, topics=args.topics,
                    loop=args.loop, start_s=args.start, duration_s=args.duration,
                    wait_for_subscribers_s=args.wait_for_subscribers, clock_hz=args.clock_hz,
                    remap=args.remap, delay_s=args.delay)
    emit(args, result, f"replayed {result['message_count']} messages on "
                       f"{len(result['published'])} topics "
                       f"({result['bag_time_s']:.3f} s of bag time at {args.rate:g}x)")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from dexgrip_ros.bags.plot import plot_bag

    at = parse_float_list(args.at, "--at") if args.at else []
    result = plot_bag(args.bag, args.output, at)
    emit(args, result, f"wrote {args.output} ({result['duration_s']:.2f} s of "
                       f"{', '.join(result['digits'])})")
    return 0


def _record(args: argparse.Namespace) -> int:
    import json

    from dexgrip_ros import recorder_node
    from dexgrip_ros.bags.filters import TopicFilter
    from dexgrip_ros.bags.writer import CHUNK_SIZE_MAX, CHUNK_SIZE_MIN, make_bag_directory
    from dexgrip_ros.errors import UserError

    # the node's own ranges, checked here so the message names the option (exit 2)
    lo, hi = recorder_node.FLUSH_PERIOD_S
    if not lo <= args.flush_period <= hi:  # NaN fails too
        raise UserError(f"--flush-period must be in [{lo:g}, {hi:g}] s, "
                        f"got {args.flush_period:g}")
    if not CHUNK_SIZE_MIN <= args.chunk_size <= CHUNK_SIZE_MAX:
        raise UserError(f"--chunk-size must be in [{CHUNK_SIZE_MIN}, {CHUNK_SIZE_MAX}] bytes "
                        f"(1 KiB to 1 GiB), got {args.chunk_size}")
    TopicFilter(args.topics or [], args.exclude or [])  # a bad entry: one line, exit 2
    output = args.output or Path(recorder_node.default_bag_name())
    make_bag_directory(output)  # unwritable or existing: one line, exit 2
    params = {"output": str(output), "compression": args.compression,
              "chunk_size": args.chunk_size, "flush_period_s": args.flush_period,
              "include_hidden": args.include_hidden, "use_sim_time": args.use_sim_time}
    if args.topics:
        params["topics"] = args.topics
    if args.exclude:
        params["exclude"] = args.exclude
    ros_args = []
    for name, value in params.items():
        ros_args += ["-p", f"{name}:={json.dumps(value)}"]  # JSON is YAML: lists, quoting
    return recorder_node.main(["dexgrip-record", "--ros-args", *ros_args])


def _bench_record(args: argparse.Namespace) -> int:
    from dexgrip_ros.bags.bench import bench_record

    r = bench_record(args.duration, args.real_time_factor, out_dir=args.keep)
    dropped = sum(r["dropped"].values())
    emit(args, r, f"recorded {r['message_count']} messages over {r['sim_s']:.1f} sim s "
                  f"(>= {r['sim_s'] / r['sim_wall_s']:.2f}x real time): {dropped} dropped on the "
                  f"tactile streams, {r['mb_per_sim_s']:.2f} MB per sim s, recorder CPU "
                  f"{100 * r['recorder_cpu_share']:.1f} % (sim {100 * r['sim_cpu_share']:.1f} %)")
    return 0


def register_benches(subparsers) -> None:
    """Add ``record`` to ``dexgrip bench``."""
    p = subparsers.add_parser("record", help="the recorder on the free-running default graph: "
                                             "drops, MB per sim second, CPU share")
    p.add_argument("--duration", type=float, default=60.0, help="wall seconds (default 60)")
    p.add_argument("--real-time-factor", type=float, default=1.0,
                   help="simulator speed (default 1)")
    p.add_argument("--keep", type=Path, default=None, metavar="DIR",
                   help="keep the bag and the nodes' logs in DIR (default: a temporary "
                        "directory, removed)")
    add_output_args(p, plot=False)
    p.set_defaults(func=_bench_record)


def register_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``bag``, ``replay`` and ``plot`` to the ``dexgrip`` command."""
    from dexgrip_ros.cli import OneLineParser

    bag = sub.add_parser("bag", help="inspect and repair MCAP bags (rosbag2 layout)")
    bags = bag.add_subparsers(dest="bag_command", metavar="COMMAND", parser_class=OneLineParser)
    bags.required = True
    p = bags.add_parser("info", help="topics, types, counts, duration, size, compression "
                                     "(the layout of 'ros2 bag info')")
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    add_output_args(p, plot=False)
    p.set_defaults(func=_bag_info)
    p = bags.add_parser("repair", help="rebuild a bag whose recording was cut short or whose "
                                       "chunks are damaged: keeps every readable chunk, the "
                                       "original as <file>.orig; a sound bag is left "
                                       "untouched, one being recorded refused")
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd",
                   help="chunk compression of the rewritten file (default zstd)")
    add_output_args(p, plot=False)
    p.set_defaults(func=_bag_repair)
    p = bags.add_parser("filter", help="a new bag with some of a bag's topics (types, schemas, "
                                       "QoS and timing kept)")
    p.add_argument("bag", type=Path, help="bag directory or .mcap file to read")
    p.add_argument("output", type=Path, help="bag directory to create (must not exist)")
    p.add_argument("--topics", nargs="+", action="extend", metavar="TOPIC", default=None,
                   help="topic names or shell patterns to keep (default: every topic)")
    p.add_argument("--exclude", nargs="+", action="extend", metavar="TOPIC", default=None,
                   help="topic names or shell patterns to leave out")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd",
                   help="chunk compression of the new bag (default zstd)")
    add_output_args(p, plot=False)
    p.set_defaults(func=_bag_filter)

    p = sub.add_parser("record", help="record every topic (or --topics) into an MCAP bag "
                                      "until Ctrl-C: recorder_node in this process")
    p.add_argument("-o", "--output", type=Path, default=None, metavar="DIR",
                   help="bag directory to create (default rosbag2_<date>-<time>)")
    p.add_argument("--topics", nargs="+", action="extend", metavar="TOPIC", default=None,
                   help="topic names or shell patterns to record (default: every topic)")
    p.add_argument("--exclude", nargs="+", action="extend", metavar="TOPIC", default=None,
                   help="topic names or shell patterns not to record")
    p.add_argument("--include-hidden", action="store_true", help="also record hidden topics")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd",
                   help="MCAP chunk compression (default zstd)")
    p.add_argument("--chunk-size", type=int, default=1024 * 1024, metavar="BYTES",
                   help="MCAP chunk size, 1024 to 1073741824 (default 1 MiB)")
    p.add_argument("--flush-period", type=float, default=1.0, metavar="S",
                   help="write a chunk at least every S seconds, 0.05 to 60 (what a crash "
                        "can lose)")
    p.add_argument("--use-sim-time", action="store_true",
                   help="stamp messages with /clock time instead of the wall clock")
    p.set_defaults(func=_record)

    p = sub.add_parser("replay", help="republish a bag's messages with their timing and QoS")
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    p.add_argument("--rate", type=float, default=1.0,
                   help="speed factor, 0.001 to 1000 (default 1)")
    p.add_argument("--clock", action="store_true",
                   help="publish /clock with the bag's time (for use_sim_time nodes)")
    p.add_argument("--clock-hz", type=float, default=100.0, help="/clock rate (default 100 Hz)")
    p.add_argument("--topics", nargs="+", action="extend", metavar="TOPIC", default=None,
                   help="replay only these topics (default: all)")
    p.add_argument("--loop", action="store_true",
                   help="start again at the end of the window, until Ctrl-C (a window "
                        "without messages or of no length is refused)")
    p.add_argument("--start", type=float, default=0.0, metavar="S",
                   help="skip the first S seconds of the bag (at most 1e9)")
    p.add_argument("--duration", type=float, default=None, metavar="D",
                   help="replay D seconds of the bag")
    p.add_argument("--delay", type=float, default=0.0, metavar="S",
                   help="sleep S seconds (at most 3600) before playing (after "
                        "--wait-for-subscribers)")
    p.add_argument("--remap", nargs="+", action="extend", metavar="FROM:=TO", default=None,
                   help="publish a topic under another name (ROS remapping rules)")
    p.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                   help="wait up to S seconds (at most 3600) for a subscriber on every topic "
                        "before starting")
    add_output_args(p, plot=False)
    p.set_defaults(func=_replay)

    p = sub.add_parser("plot", help="the grip-lift figure (forces, height, spike rasters) "
                                    "of a recorded lift")
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    p.add_argument("-o", "--output", type=Path, default=Path("lift.png"),
                   help="PNG to write (default lift.png)")
    p.add_argument("--at", default=None, metavar="T1,T2,...",
                   help="add taxel heat maps at these times (s from the first sample)")
    add_output_args(p, plot=False)
    p.set_defaults(func=_plot)
