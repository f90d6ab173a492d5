"""``dexgrip figures``: regenerate every figure under ``docs/figures/`` from the code.

Each figure is the ``--plot`` (or ``-o``) output of one ``dexgrip`` command, listed
in :data:`FIGURES` with the exact arguments that made the committed PNG, so a
figure in the docs is always one command away from the code that draws it. A
test checks that every PNG in ``docs/figures/`` has an entry here and that every
entry's command line parses.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from dexgrip_ros.errors import UserError

#: figure file -> the dexgrip command that draws it (its output option comes last).
FIGURES: dict[str, list[str]] = {
    "sim_press_profiles.png": ["experiment", "press", "--mu", "0.5", "--plot"],
    "sim_slip_ramp.png": ["experiment", "slip-ramp", "--mu", "0.5", "--normal", "2", "--plot"],
    "sim_same_ratio.png": ["experiment", "same-ratio", "--plot"],
    "sim_scripted_lift.png": ["experiment", "scripted-lift", "--slip", "--plot"],
    "afferent_signatures.png": ["experiment", "afferent-signatures", "--plot"],
    "afferent_liftoff.png": ["experiment", "liftoff", "--plot"],
    "estimation_friction_thesis.png": ["eval", "friction", "--protocol", "thesis", "--plot"],
    "estimation_friction_thesis-rings.png": ["eval", "friction", "--protocol", "thesis-rings",
                                             "--plot"],
    "estimation_friction_thesis-rings-slow.png": ["eval", "friction", "--protocol",
                                                  "thesis-rings-slow", "--plot"],
    "estimation_friction_grasp.png": ["eval", "friction", "--protocol", "grasp", "--plot"],
    "estimation_slip_thesis.png": ["eval", "slip", "--protocol", "thesis", "--plot"],
    "estimation_slip_thesis-forces.png": ["eval", "slip", "--protocol", "thesis-forces",
                                          "--plot"],
    "estimation_slip_loop.png": ["eval", "slip", "--protocol", "loop", "--plot"],
    "estimation_slip_histogram.png": ["experiment", "slip-histogram", "--plot"],
    "bag_scripted_lift.png": ["plot", "bags/scripted_lift", "--at", "0.3,1.0", "-o"],
    "graph_ticks.png": ["bench", "graph", "--rounds", "2", "--plot"],
    "control_torque_lift.png": ["lift", "--material", "wood", "--mass", "0.4",
                                "--com-offset", "0.015,0,0", "--plot"],
    "robustness_faults.png": ["suite", "config/suites/standard.yaml", "--faults",
                              "config/faults/partial_failure.yaml", "--in-process", "--jobs",
                              "2", "--plot"],
    "robustness_sweep.png": ["suite", "config/suites/sweep12.yaml", "--faults",
                             "config/faults/sensitivity.yaml", "--in-process", "--jobs", "2",
                             "--plot"],
    "robustness_soak.png": ["soak", "--driver", "closed-loop", "--minutes", "30",
                            "--sample-s", "10", "--plot"],
}


def default_out_dir() -> Path:
    """``docs/figures`` of the source tree."""
    return Path(__file__).resolve().parents[1] / "docs" / "figures"


def command_for(name: str, out_dir: Path) -> list[str]:
    """The full argv of figure ``name`` writing into ``out_dir``.

    Paths in the command (the sample bag) are relative to the repository root.
    """
    if name not in FIGURES:
        raise UserError(f"unknown figure '{name}' (known: {', '.join(sorted(FIGURES))})")
    root = Path(__file__).resolve().parents[1]
    argv = [str(root / a) if a.startswith("bags/") else a for a in FIGURES[name]]
    return [*argv, str(out_dir / name)]


def register_command(sub: argparse._SubParsersAction) -> None:
    """Add the ``figures`` sub-command."""
    p = sub.add_parser("figures", help="regenerate every figure under docs/figures/ from the code",
                       description="Regenerate every figure under docs/figures/ from the "
                                   "command listed for it (dexgrip figures --list).")
    p.add_argument("--only", default=None, metavar="A,B",
                   help="just these figures (file names, with or without .png)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write into DIR instead of docs/figures")
    p.add_argument("--list", action="store_true", help="print each figure and its command")
    p.set_defaults(func=_figures)


def _figures(args: argparse.Namespace) -> int:
    from dexgrip_ros.cli import main as dexgrip

    out = args.out or default_out_dir()
    names = list(FIGURES)
    if args.only:
        names = [n if n.endswith(".png") else f"{n}.png"
                 for n in (x.strip() for x in args.only.split(",")) if n]
    if args.list:
        for name in names:
            print(f"{name}: dexgrip {' '.join(command_for(name, out))}")
        return 0
    commands = [command_for(name, out) for name in names]    # all names checked first
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out}: {exc.strerror}") from None
    failed = []
    for name, argv in zip(names, commands, strict=True):
        t0 = time.monotonic()
        print(f"[figures] {name}: dexgrip {' '.join(argv)}", flush=True)
        code = dexgrip(argv)
        print(f"[figures] {name}: {'done' if code == 0 else f'failed ({code})'} in "
              f"{time.monotonic() - t0:.0f} s", flush=True)
        if code != 0:
            failed.append(name)
    if failed:
        raise UserError(f"{len(failed)} figure(s) failed: {', '.join(failed)}")
    return 0
