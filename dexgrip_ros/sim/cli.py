"""``dexgrip experiment press|slip-ramp|same-ratio|scripted-lift`` and ``dexgrip bench sim``."""

from __future__ import annotations

import argparse

import numpy as np

from dexgrip_ros.cliutil import add_output_args, emit, parse_float_list, plot_path, seed_arg
from dexgrip_ros.errors import UserError
from dexgrip_ros.sim.skin import SkinConfig


def _grid_args(p: argparse.ArgumentParser, default: SkinConfig) -> None:
    p.add_argument("--rows", type=int, default=default.rows,
                   help=f"taxel rows per pad (default {default.rows})")
    p.add_argument("--cols", type=int, default=default.cols,
                   help=f"taxel columns per pad (default {default.cols})")
    p.add_argument("--pitch-mm", type=float, default=default.pitch_m * 1e3,
                   help=f"taxel pitch in mm (default {default.pitch_m * 1e3:g})")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the sensor noise (default 0)")


def _skin(args: argparse.Namespace) -> SkinConfig:
    if not np.isfinite(args.pitch_mm) or args.pitch_mm <= 0:
        raise UserError(f"--pitch-mm must be positive, got {args.pitch_mm}")
    return SkinConfig(rows=args.rows, cols=args.cols, pitch_m=args.pitch_mm * 1e-3).validate()


def _report(args: argparse.Namespace, res: dict, summary: str, path, plot) -> int:
    """Draw the figure if ``--plot`` was given, then print the summary or the JSON."""
    if path:
        plot(path)
        summary += f"\nfigure: {path}"
    emit(args, res, summary)
    return 0


def _press(args: argparse.Namespace) -> int:
    from dexgrip_ros.sim.experiments import plot_press, run_press

    path = plot_path(args)
    res = run_press(args.mu, increments=args.increments, seed=args.seed, skin=_skin(args))
    prof = np.array(res["profile_shear_x_n"])[-1] * 1e3
    summary = (f"press mu={res['mu']:g}: {res['increments']} increments to "
               f"{res['depth_m'][-1] * 1e3:.2f} mm, "
               f"normal force {res['normal_force_n'][-1]:.2f} N, "
               f"slipping share {res['slip_fraction'][-1]:.2f}\n"
               f"central-line shear F_x at the end (mN): "
               + " ".join(f"{v:.1f}" for v in prof))
    return _report(args, res, summary, path, lambda p: plot_press(res, p))


def _slip_ramp(args: argparse.Namespace) -> int:
    from dexgrip_ros.sim.experiments import plot_slip_ramp, run_slip_ramp

    path = plot_path(args)
    res = run_slip_ramp(args.mu, normal_n=args.normal, steps=args.steps, seed=args.seed,
                        skin=_skin(args))
    err = res["max_abs_error_cm"]
    summary = (f"slip-ramp mu={res['mu']:g} N={res['normal_n']:g} N "
               f"({res['contact_taxels']} contact taxels): gross slip at "
               f"Q/muP={res['gross_slip_q_over_mu_p']:.3f}; slipping share vs "
               f"Cattaneo-Mindlin: max error {err:.3f} for Q/muP in [0.1, 0.9]; "
               f"monotonic={res['monotonic']}; first slip at r/a="
               f"{res['first_slip_radius_ratio']:.2f}")
    return _report(args, res, summary, path, lambda p: plot_slip_ramp(res, p))


def _same_ratio(args: argparse.Namespace) -> int:
    from dexgrip_ros.sim.experiments import plot_same_ratio, run_same_ratio

    path = plot_path(args)
    mus = parse_float_list(args.mu, "--mu")
    if not (np.isfinite(args.mass) and 0 < args.mass <= 5):
        raise UserError(f"--mass must be in (0, 5] kg, got {args.mass}")
    if not (np.isfinite(args.load_per_grip) and 0 < args.load_per_grip <= 3):
        raise UserError(f"--load-per-grip must be in (0, 3], got {args.load_per_grip}")
    res = run_same_ratio(mus, mass_kg=args.mass, load_per_grip=args.load_per_grip,
                         seed=args.seed, skin=_skin(args))
    parts = [f"mu={r['mu']:g} {'lifts' if r['lifted'] else 'slides, no lift'} "
             f"(height {r['max_height_m'] * 1e3:.1f} mm, max slipping share "
             f"{r['max_slip_fraction']:.2f})" for r in res["runs"]]
    summary = (f"same-ratio {res['mass_kg']:g} kg, GF:LF = {res['grip_to_load_ratio']:.2f}: "
               + "; ".join(parts))
    return _report(args, res, summary, path, lambda p: plot_same_ratio(res, p))


def _scripted_lift(args: argparse.Namespace) -> int:
    from dexgrip_ros.sim.experiments import plot_lift
    from dexgrip_ros.sim.lift import scripted_lift

    path = plot_path(args)
    rec = scripted_lift(skin=_skin(args), slip_perturbation=args.slip, seed=args.seed)
    res = rec.summary()
    summary = (f"scripted lift ({rec.spec.material.name}, {rec.spec.mass:.3f} kg): height "
               f"{res['max_object_lift_m'] * 1e3:.1f} mm; events: "
               + ", ".join(f"{n} {a:.3f}-{b:.3f} s" for n, a, b in rec.events))
    return _report(args, res, summary, path, lambda p: plot_lift(rec, p))


def register_experiments(subparsers) -> None:
    """Add ``press``, ``slip-ramp``, ``same-ratio``, ``scripted-lift`` to ``dexgrip experiment``."""
    d = SkinConfig()
    p = subparsers.add_parser("press", help="§5.2: press a flat object onto one fingertip")
    p.add_argument("--mu", type=float, default=0.5, help="friction coefficient (default 0.5)")
    p.add_argument("--increments", type=int, default=100, help="indentation increments (100)")
    _grid_args(p, d)
    add_output_args(p)
    p.set_defaults(func=_press)

    from dexgrip_ros.sim.experiments import SLIP_RAMP_SKIN

    p = subparsers.add_parser("slip-ramp",
                              help="constant normal load, tangential ramp to gross slip")
    p.add_argument("--mu", type=float, default=0.5, help="friction coefficient (default 0.5)")
    p.add_argument("--normal", type=float, default=2.0, help="normal load in N (default 2)")
    p.add_argument("--steps", type=int, default=200, help="ramp steps (default 200)")
    _grid_args(p, SLIP_RAMP_SKIN)
    add_output_args(p)
    p.set_defaults(func=_slip_ramp)

    p = subparsers.add_parser("same-ratio",
                              help="Fig. 5.29-5.31: same grip:load ratio for several mu")
    p.add_argument("--mu", default="0.5,0.7,0.9", help="comma-separated mu (0.5,0.7,0.9)")
    p.add_argument("--mass", type=float, default=0.2, help="object mass in kg (default 0.2)")
    p.add_argument("--load-per-grip", type=float, default=0.6,
                   help="load force per digit / grip force (default 0.6)")
    _grid_args(p, d)
    add_output_args(p)
    p.set_defaults(func=_same_ratio)

    p = subparsers.add_parser("scripted-lift",
                              help="the open-loop scripted lift: height, forces, slip, events")
    p.add_argument("--slip", action="store_true", help="add the hold-phase slip perturbation")
    _grid_args(p, d)
    add_output_args(p)
    p.set_defaults(func=_scripted_lift)


def _bench_sim(args: argparse.Namespace) -> int:
    from dexgrip_ros.sim.bench import bench_sim

    if not (1 <= args.repeats <= 100):
        raise UserError(f"--repeats must be in [1, 100], got {args.repeats}")
    if not (np.isfinite(args.duration) and 0.05 <= args.duration <= 2.5):
        raise UserError(f"--duration must be in [0.05, 2.5] s, got {args.duration}")
    res = bench_sim(repeats=args.repeats, duration_s=args.duration, pin=not args.no_pin)
    lines = [f"bench sim: scripted lift ({res['duration_s']:g} s at 1 kHz), median of "
             f"{res['repeats']} runs"]
    for g in res["grids"]:
        s = g["step_us"]
        lines.append(f"  {g['grid']:>6}: {g['real_time_factor']:.2f}x real time "
                     f"(min {g['real_time_factor_min']:.2f}, max {g['real_time_factor_max']:.2f}; "
                     f"per CPU second {g['real_time_factor_cpu']:.2f}x);"
                     f" per step {s['total']:.0f} us = physics {s['physics']:.0f} + skin "
                     f"{s['skin']:.0f} + recording {s['recording']:.0f}")
    lines.append(f"  targets: default >= {res['targets']['default']:g}x, 29x29 >= "
                 f"{res['targets']['29x29']:g}x, skin <= {res['skin_target_us']:g} us -> "
                 f"{'met' if res['meets_targets'] else 'NOT met'}")
    emit(args, res, "\n".join(lines))
    return 0


def register_benches(subparsers) -> None:
    """Add ``sim`` to ``dexgrip bench``."""
    p = subparsers.add_parser("sim", help="real-time factor of the scripted lift")
    p.add_argument("--repeats", type=int, default=5, help="runs per grid (default 5)")
    p.add_argument("--duration", type=float, default=2.5,
                   help="simulated seconds of the lift per run (default 2.5, the whole lift)")
    p.add_argument("--no-pin", action="store_true", help="do not pin to one CPU")
    add_output_args(p, plot=False)
    p.set_defaults(func=_bench_sim)
