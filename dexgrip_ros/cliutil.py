"""Small helpers shared by every ``dexgrip`` sub-command.

Each sub-command prints a short human summary by default, a JSON document
with ``--json``, can write a PNG figure with ``--plot PATH``, and shows a
progress bar on stderr for long work.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from dexgrip_ros.errors import UserError

T = TypeVar("T")


def add_output_args(parser: argparse.ArgumentParser, plot: bool = True) -> None:
    """Add the ``--json`` and (optionally) ``--plot PATH`` options."""
    parser.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    if plot:
        parser.add_argument("--plot", metavar="PATH", type=Path, default=None,
                            help="also write a PNG figure to PATH")


def _jsonable(value: Any) -> Any:
    """Turn numpy scalars/arrays and non-finite floats into plain JSON values."""
    try:
        import numpy as np
    except ImportError:  # pragma: no cover - numpy is a hard dependency
        np = None
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if np is not None and isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if np is not None and isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def emit(args: argparse.Namespace, result: dict[str, Any], summary: str) -> None:
    """Print ``result`` as JSON if ``--json`` was given, else the summary."""
    if getattr(args, "json", False):
        json.dump(_jsonable(result), sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print(summary)


def plot_path(args: argparse.Namespace) -> Path | None:
    """The validated ``--plot`` path (parent directory created), or None.

    Checked before the work starts, so a long experiment never ends in a
    traceback because its figure cannot be written.
    """
    path = getattr(args, "plot", None)
    if path is None:
        return None
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise UserError(f"--plot expects a .png path, got '{path}'")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--plot {path}: cannot create {path.parent} ({exc.strerror})") from None
    existed = path.exists()
    try:                      # the one sure test: create (or open) the file now
        with open(path, "ab"):
            pass
    except OSError as exc:
        raise UserError(f"--plot {path}: cannot write there ({exc.strerror})") from None
    if not existed:
        path.unlink()
    return path


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (figures go to files)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, dpi: int = 110) -> Path:
    """Lay out, write as PNG and close a matplotlib figure; UserError if it can't be written."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        fig.tight_layout()
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi)
    except OSError as exc:
        raise UserError(f"cannot write figure {path}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return path


#: Largest seed the CLI accepts: the nodes' ``seed`` parameters are int32.
SEED_MAX = 2**31 - 1


def seed_arg(text: str) -> int:
    """Argparse type of a ``--seed``: an integer in 0..SEED_MAX."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got '{text}'") from None
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"expected an integer in 0..{SEED_MAX}, got '{text}'")
    return value


def bounded(kind: type, lo: float, hi: float, lo_open: bool = False):
    """Argparse type: a ``kind`` (int or float) in [lo, hi] (or (lo, hi] with ``lo_open``)."""
    low = f"({lo:g}" if lo_open else f"[{lo:g}"

    def parse(text: str):
        try:
            value = kind(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"expected a number in {low}, {hi:g}], "
                                             f"got '{text}'") from None
        if not (value > lo if lo_open else value >= lo) or not value <= hi:  # NaN fails too
            raise argparse.ArgumentTypeError(f"expected a number in {low}, {hi:g}], "
                                             f"got '{text}'")
        return value
    return parse


def progress(iterable: Iterable[T], total: int | None = None, desc: str = "") -> Iterator[T]:
    """Wrap ``iterable`` in a progress bar on stderr (silent when not a TTY)."""
    from tqdm import tqdm

    yield from tqdm(iterable, total=total, desc=desc, file=sys.stderr,
                    disable=not sys.stderr.isatty(), leave=False)


def parse_float_list(text: str, name: str) -> list[float]:
    """Parse ``"0.5,0.7,0.9"`` into floats, with a one-line error on bad input."""
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise UserError(f"{name}: expected comma-separated numbers, got '{text}'") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise UserError(f"{name}: expected finite comma-separated numbers, got '{text}'")
    return values
