"""``dexgrip experiment afferent-signatures|liftoff`` and ``dexgrip bench afferents``."""

from __future__ import annotations

import argparse

from dexgrip_ros.cliutil import add_output_args, bounded, emit, plot_path, seed_arg
from dexgrip_ros.errors import UserError

_CLASSES = ("FA_I", "SA_I", "FA_II", "SA_II")


def _int_list(text: str) -> list[int]:
    try:
        vals = [int(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got '{text}'") from None
    if not vals or any(v < 1 or v > 10_000_000 for v in vals):
        raise argparse.ArgumentTypeError(f"expected unit counts in 1..10000000, got '{text}'")
    return vals


def register_experiments(subparsers) -> None:
    p = subparsers.add_parser(
        "afferent-signatures",
        help="afferent spike counts per event of the scripted lift with a slip (Table 2.1)")
    add_output_args(p)
    p.add_argument("--seed", type=seed_arg, default=0, help="simulator and noise seed (default 0)")
    p.set_defaults(func=cmd_signatures)
    p = subparsers.add_parser(
        "liftoff", help="does FA-II signal lift-off? spikes after it and during loading, "
                        "per object mass and material")
    add_output_args(p)
    p.add_argument("--mass", default="0.1,0.2,0.4",
                   help="comma-separated object masses in kg (default 0.1,0.2,0.4)")
    p.add_argument("--material", default="silk,plastic,sandpaper",
                   help="comma-separated material names from config/materials.yaml "
                        "(default silk,plastic,sandpaper)")
    p.add_argument("--seed", type=seed_arg, default=0, help="simulator and noise seed (default 0)")
    p.set_defaults(func=cmd_liftoff)


def register_benches(subparsers) -> None:
    p = subparsers.add_parser("afferents",
                              help="unit-steps per second of the afferent model, one core")
    add_output_args(p, plot=False)
    p.add_argument("--units", type=_int_list, default=None,
                   help="comma-separated population sizes (default 1000,17000,100000)")
    p.add_argument("--duration", type=bounded(float, 0.0, 3600.0, lo_open=True), default=0.5,
                   help="simulated seconds per repeat, up to 3600 (default 0.5)")
    p.add_argument("--block", type=bounded(int, 1, 10_000), default=10,
                   help="samples per process() call, like a node message (default 10)")
    p.add_argument("--repeats", type=bounded(int, 1, 1000), default=5,
                   help="repeats, sizes timed in turn within each (median, default 5)")
    p.set_defaults(func=cmd_bench)


def cmd_signatures(args: argparse.Namespace) -> int:
    from dexgrip_ros.afferents.experiments import run_signatures

    path = plot_path(args)
    try:
        result = run_signatures(seed=args.seed, plot=path)
    except ImportError as exc:  # pragma: no cover - simulator not installed
        raise UserError(f"the simulator is not available: {exc}") from None
    lines = [f"afferent signatures of the scripted lift (seed {args.seed}); spikes, both digits",
             f"{'event':14s} {'window':>8s} " + " ".join(f"{c:>6s}" for c in _CLASSES)]
    steady = dict(result["reference"]["steady_hold"], event="(steady hold)")
    rows = list(result["events"]) + [steady]
    for e in rows:
        lines.append(f"{e['event']:14s} {e['duration_s'] * 1e3:6.0f}ms "
                     + " ".join(f"{e['counts'][c]:6d}" for c in _CLASSES))
    if path is not None:
        lines.append(f"figure: {path}")
    emit(args, result, "\n".join(lines))
    return 0


def cmd_liftoff(args: argparse.Namespace) -> int:
    from dexgrip_ros.afferents.experiments import run_liftoff_sweep
    from dexgrip_ros.cliutil import parse_float_list

    masses = parse_float_list(args.mass, "--mass")   # range: the object spec checks it
    materials = [m.strip() for m in args.material.split(",") if m.strip()]
    if not materials:
        raise UserError(f"--material: expected comma-separated names, got '{args.material}'")
    path = plot_path(args)
    result = run_liftoff_sweep(masses=masses, materials=materials, seed=args.seed, plot=path)
    lines = [f"FA-II at lift-off, scripted lift (seed {args.seed}): spikes in the "
             f"{result['window_s'] * 1e3:.0f} ms after the table lets go, and during loading",
             f"{'object':22s} {'lift-off':>8s} {'thumb':>6s} {'finger':>6s} {'loading':>8s} "
             f"{'latency':>8s}  detected"]
    for r in result["runs"]:
        obj = f"{r['material']} {r['mass_kg']:g} kg"
        if r["t_liftoff_s"] is None:
            lines.append(f"{obj:22s} {'none':>8s}")
            continue
        lat = r["first_spike_latency_s"]
        lines.append(f"{obj:22s} {r['t_liftoff_s']:7.3f}s {r['fa_ii_after']['thumb']:6d} "
                     f"{r['fa_ii_after']['finger']:6d} {r['fa_ii_loading']:8d} "
                     f"{'-' if lat is None else f'{lat * 1e3:.0f} ms':>8s}  "
                     f"{'yes' if r['detected'] else 'no'}")
    lines.append(f"detected in {result['detected']} of {result['cases']}")
    if path is not None:
        lines.append(f"figure: {path}")
    emit(args, result, "\n".join(lines))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from dexgrip_ros.afferents.bench import DEFAULT_UNITS, run_bench

    result = run_bench(units=args.units or DEFAULT_UNITS, duration_s=args.duration,
                       block=args.block, repeats=args.repeats)
    lines = [f"afferent model, dt = 1 ms, blocks of {args.block} samples, one core, "
             f"median of {args.repeats}"]
    for r in result["results"]:
        lines.append(f"{r['units']:7d} units: {r['unit_steps_per_s'] / 1e6:7.1f} M unit-steps/s, "
                     f"{r['real_time_factor']:6.1f}x real time (mean rate "
                     f"{r['mean_rate_hz']:.0f} imp/s)")
    emit(args, result, "\n".join(lines))
    return 0
