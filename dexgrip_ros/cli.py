"""The ``dexgrip`` command: experiments, benchmarks and tools around the node graph.

Sub-commands are registered by the parts of the package that own them
(``dexgrip_ros.<part>.cli``), so each part's options live next to its code:
``register_experiments`` and ``register_benches`` add to ``dexgrip experiment``
and ``dexgrip bench``, ``register_commands`` adds top-level sub-commands.
Every sub-command prints a short summary (``--json`` for machines) and exits
non-zero with a one-line reason on bad input, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence

from dexgrip_ros import __version__
from dexgrip_ros.errors import UserError

# Parts that contribute commands, experiments or benchmarks, in the order they are listed
# (each through its ``cli`` module's register_commands / _experiments / _benches).
PARTS = ("dexgrip_ros.memory", "dexgrip_ros.graph", "dexgrip_ros.sim", "dexgrip_ros.afferents",
         "dexgrip_ros.estimation", "dexgrip_ros.bags", "dexgrip_ros.control")


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is a single line on stderr (exit 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _part_cli(part: str):
    """The ``cli`` module of a part, or None where that part is not installed."""
    if importlib.util.find_spec(part) is None or importlib.util.find_spec(f"{part}.cli") is None:
        return None
    return importlib.import_module(f"{part}.cli")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="dexgrip", description=__doc__.split("\n\n")[0])
    parser.add_argument("--version", action="version", version=f"dexgrip {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True

    experiment = sub.add_parser("experiment", help="run one of the thesis's simulated experiments")
    experiments = experiment.add_subparsers(dest="experiment", metavar="NAME",
                                            parser_class=OneLineParser)
    experiments.required = True
    bench = sub.add_parser("bench", help="measure performance (--json for machines)")
    benches = bench.add_subparsers(dest="bench", metavar="NAME", parser_class=OneLineParser)
    benches.required = True
    for part in PARTS:
        module = _part_cli(part)
        if module is None:
            continue
        if hasattr(module, "register_commands"):  # top-level sub-commands of the part
            module.register_commands(sub)
        if hasattr(module, "register_experiments"):
            module.register_experiments(experiments)
        if hasattr(module, "register_benches"):
            module.register_benches(benches)
    from dexgrip_ros.figures import register_command as register_figures  # spans every part

    register_figures(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``dexgrip`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"dexgrip: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dexgrip: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
