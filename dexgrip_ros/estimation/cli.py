"""``dexgrip train|eval friction|slip``, ``experiment slip-histogram``, ``bench estimators``."""

from __future__ import annotations

import argparse
from pathlib import Path

from dexgrip_ros.cliutil import add_output_args, emit, parse_float_list, plot_path
from dexgrip_ros.errors import UserError

_TASKS = ("friction", "slip")
_TARGET = {"friction": "mu", "slip": "slipping share"}


def _jobs(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got '{text}'") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got '{text}'")
    return v


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("task", choices=_TASKS, help="friction (§5.2) or slip (§5.3)")
    p.add_argument("--protocol", default="thesis",
                   choices=("thesis", "thesis-rings", "thesis-rings-slow", "thesis-forces", "loop",
                            "grasp"),
                   help="dataset protocol (default thesis; thesis-rings: friction, every "
                        "FA-I of the pad in radius rings; thesis-rings-slow: the same rings "
                        "from a 3x slower press (300 ms); thesis-forces: slip, the central "
                        "line's taxel forces; loop: slip every 10 ms control tick from the "
                        "digit's spikes of the last 20 ms and its taxel forces; grasp: "
                        "friction per digit from its spikes over the preload's window)")
    p.add_argument("--models-dir", type=Path, default=None,
                   help="where the models are (default: the package's models/)")
    p.add_argument("--cache-dir", type=Path, default=None,
                   help="dataset cache (default $DEXGRIP_CACHE_DIR or ~/.cache/dexgrip/datasets)")
    p.add_argument("--jobs", type=_jobs, default=None,
                   help="processes that simulate trials (default: every core)")


def _os_errors(func):
    """A file that cannot be read or written (cache, models, figure) is a one-line error."""
    import functools

    @functools.wraps(func)
    def run(args: argparse.Namespace) -> int:
        from dexgrip_ros.estimation.datasets import cache_dir

        try:
            # before any simulation: a cache that cannot be written fails at once
            Path(getattr(args, "cache_dir", None) or cache_dir()).mkdir(parents=True,
                                                                         exist_ok=True)
            return func(args)
        except OSError as exc:
            where = exc.filename or ""
            raise UserError(f"{where}: {exc.strerror or exc}" if where else str(exc)) from None

    return run


def _fmt(m: dict) -> str:
    text = (f"MAE {m['mae']:.4f}  MSE {m['mse']:.5f}  R {m['r']:.4f}  "
            f"slope {m['slope']:.3f}  intercept {m['intercept']:+.4f}  n {m['n']}")
    if "onsets" in m:
        def num(v, f):
            return "n/a" if v is None else format(v, f)

        text += (f"\n          onset latency median {num(m['onset_latency_ms_median'], '.0f')} ms "
                 f"({m['onsets_detected']}/{m['onsets']} onsets detected, threshold "
                 f"{m['threshold']:g}), false alarms {num(m['false_alarms_per_10s'], '.2f')} "
                 f"per 10 s of hold ({m['false_alarms']} in {m['steady_hold_s']:.1f} s)")
    return text


def _grasp_task(args: argparse.Namespace) -> bool:
    """Whether ``args`` asks for the in-grasp friction protocol (only friction has one)."""
    if args.protocol != "grasp":
        return False
    if args.task != "friction":
        raise UserError(f"{args.task}: unknown protocol 'grasp' (the in-grasp protocol is "
                        "friction's)")
    return True


def _loop_task(args: argparse.Namespace) -> bool:
    """Whether ``args`` asks for the in-loop slip protocol (only slip has one)."""
    if args.protocol != "loop":
        return False
    if args.task != "slip":
        raise UserError(f"{args.task}: unknown protocol 'loop' (the in-loop protocol is slip's)")
    return True


@_os_errors
def cmd_train(args: argparse.Namespace) -> int:
    import dataclasses

    from dexgrip_ros.estimation import datasets
    from dexgrip_ros.estimation.pipeline import TRAIN, model_paths, train_task

    if args.seed < 0:
        raise UserError(f"--seed must be >= 0, got {args.seed}")
    if _loop_task(args):
        from dexgrip_ros.estimation import loop

        doc = loop.train_loop(args.models_dir, dataclasses.replace(loop.TRAIN, seed=args.seed),
                              jobs=args.jobs, cache=args.cache_dir)
    elif _grasp_task(args):
        from dexgrip_ros.estimation import grasp

        doc = grasp.train_grasp(args.models_dir,
                                dataclasses.replace(grasp.TRAIN, seed=args.seed),
                                jobs=args.jobs, cache=args.cache_dir)
    else:
        datasets.default_params(args.task, args.protocol)   # a one-line error if unknown
        cfg = dataclasses.replace(TRAIN[(args.task, args.protocol)], seed=args.seed)
        doc = train_task(args.task, args.protocol, args.models_dir, cfg, jobs=args.jobs,
                         cache=args.cache_dir)
    paths = model_paths(args.task, args.protocol, args.models_dir)
    lines = [f"train {args.task} ({args.protocol}): {doc['dataset']['n_patterns']} patterns "
             f"from {doc['dataset']['n_trials']} trials"]
    for split in ("trial", "pattern"):
        s = doc["splits"][split]
        lines.append(f"  {split:7s} train {_fmt(s['train'])}")
        lines.append(f"  {split:7s} test  {_fmt(s['test'])}")
        lines.append(f"          fit in {doc['training'][split]['train_time_s']:.1f} s")
    lines.append(f"models: {paths['trial']}, {paths['pattern']}; metrics: {paths['metrics']}")
    emit(args, doc, "\n".join(lines))
    return 0


@_os_errors
def cmd_eval(args: argparse.Namespace) -> int:
    from dexgrip_ros.estimation.evaluation import plot_regression
    from dexgrip_ros.estimation.pipeline import evaluate_task

    path = plot_path(args)
    mus = None
    if args.mu_values is not None:
        mus = parse_float_list(args.mu_values, "--mu-values")
    elif args.seed is not None:
        raise UserError("--seed goes with --mu-values (fresh trials)")
    if args.seed is not None and args.seed < 0:
        raise UserError(f"--seed must be >= 0, got {args.seed}")
    if _loop_task(args):
        from dexgrip_ros.estimation import loop

        if mus is not None:
            raise UserError("--mu-values: the loop protocol's lifts draw their own mu; its "
                            "held-out lifts are the trial split")
        doc, panels = loop.evaluate_loop(args.models_dir, jobs=args.jobs, cache=args.cache_dir,
                                         cached_only=args.cached_only)
    elif _grasp_task(args):
        from dexgrip_ros.estimation import grasp

        if mus is not None:
            raise UserError("--mu-values: the grasp protocol's trials are drawn per mu, "
                            "mass, size and angle; its held-out trials are the trial split")
        doc, panels = grasp.evaluate_grasp(args.models_dir, jobs=args.jobs,
                                           cache=args.cache_dir, cached_only=args.cached_only)
    else:
        doc, panels = evaluate_task(args.task, args.protocol, args.models_dir, jobs=args.jobs,
                                    mu_values=mus, seed=args.seed, cache=args.cache_dir,
                                    cached_only=args.cached_only)
    if mus is not None:
        summary = (f"eval {args.task} ({args.protocol}) on fresh trials mu={doc['mu_values']} "
                   f"seed={doc['seed']}: {_fmt(doc)}")
    else:
        summary = "\n".join([f"eval {args.task} ({args.protocol}), test sets:"]
                            + [f"  {s:7s} {_fmt(doc['splits'][s])}" for s in ("trial", "pattern")]
                            + ([f"  thesis  {_fmt(doc['thesis_pattern_split'])} (pattern split)"]
                               if "thesis_pattern_split" in doc else []))
    if path:
        plot_regression(panels, path, f"{args.task} estimator ({args.protocol} protocol)",
                        _TARGET[args.task])
        summary += f"\nfigure: {path}"
    emit(args, doc, summary)
    return 0


@_os_errors
def cmd_slip_histogram(args: argparse.Namespace) -> int:
    from dexgrip_ros.estimation import datasets
    from dexgrip_ros.estimation.evaluation import plot_histogram, share_histogram

    path = plot_path(args)
    ds = datasets.get(datasets.default_params("slip", "thesis"), args.cache_dir, jobs=args.jobs)
    res = {"experiment": "slip-histogram", "n_patterns": int(ds.y.size),
           "n_trials": ds.n_trials, **share_histogram(ds.y)}
    summary = (f"slip-histogram: {res['n_patterns']} patterns of {res['n_trials']} lifts; "
               f"slipping share <= 40 %: {res['share_at_most_40pct']:.1%}, 50-90 %: "
               f"{res['share_50_to_90pct']:.1%}, 100 %: {res['share_100pct']:.1%}\n"
               "counts per 10 % bin: " + " ".join(str(c) for c in res["counts"]))
    if path:
        plot_histogram(ds.y, path, f"Slipping contact taxels, {res['n_patterns']} patterns "
                                   "(thesis Fig. 5.28)")
        summary += f"\nfigure: {path}"
    emit(args, res, summary)
    return 0


def register_commands(subparsers) -> None:
    """Add ``train`` and ``eval`` to ``dexgrip``."""
    p = subparsers.add_parser("train", help="generate the dataset and fit an estimator "
                                            "(models/ and its metrics JSON)")
    _common(p)
    p.add_argument("--seed", type=int, default=0, help="training seed (default 0, committed)")
    add_output_args(p, plot=False)
    p.set_defaults(func=cmd_train)
    p = subparsers.add_parser("eval", help="test an estimator: pattern and trial splits, "
                                           "or fresh trials")
    _common(p)
    p.add_argument("--mu-values", default=None, metavar="A,B,C",
                   help="simulate fresh trials at these mu and test on them")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the fresh trials (with --mu-values; default 0)")
    p.add_argument("--cached-only", action="store_true",
                   help="fail instead of (re)generating a missing or stale dataset")
    add_output_args(p)
    p.set_defaults(func=cmd_eval)


def register_experiments(subparsers) -> None:
    """Add ``slip-histogram`` to ``dexgrip experiment``."""
    p = subparsers.add_parser("slip-histogram",
                              help="Fig. 5.28: histogram of the slipping share, slip dataset")
    p.add_argument("--cache-dir", type=Path, default=None, help="dataset cache directory")
    p.add_argument("--jobs", type=_jobs, default=None, help="processes (default: every core)")
    add_output_args(p)
    p.set_defaults(func=cmd_slip_histogram)


def cmd_bench(args: argparse.Namespace) -> int:
    from dexgrip_ros.estimation.bench import bench_estimators

    if not 100 <= args.ticks <= 100000:
        raise UserError(f"--ticks must be in [100, 100000], got {args.ticks}")
    res = bench_estimators(ticks=args.ticks)
    s = res["slip_update_us"]
    summary = (f"bench estimators ({res['grid']} digit, {res['units']} units, 1 ms blocks): "
               f"SlipEstimator.update median {s['median']:.1f} us (p90 {s['p90']:.1f}), "
               f"FrictionEstimator.estimate {res['friction_estimate_us']['median']:.1f} us; "
               f"LoopSlipEstimator.update {res['loop_update_us']['median']:.1f} us per 10 ms tick; "
               f"GraspFrictionEstimator.estimate {res['grasp_estimate_us']['median']:.1f} us "
               "per digit and grasp; "
               f"target <= {res['target_us']:g} us per digit and tick -> "
               f"{'met' if res['meets_target'] else 'NOT met'}")
    emit(args, res, summary)
    return 0


def register_benches(subparsers) -> None:
    """Add ``estimators`` to ``dexgrip bench``."""
    p = subparsers.add_parser("estimators", help="microseconds per digit and tick of the "
                                                 "slip and friction estimators")
    p.add_argument("--ticks", type=int, default=2000, help="1 ms blocks per pass (2000)")
    add_output_args(p, plot=False)
    p.set_defaults(func=cmd_bench)
