"""Tick tracing: when each node of the loop published each tick's message, from inside.

Why: the closed loop's latency is "from a taxel message's publication to the GripCommand
that answers it" (issue 10). Stamping each message as it reaches an observer (the lift
client) measures the observer too: to be stamped, every stream must be delivered to it
once more (≈ 14 deliveries a tick), and sim_node builds the ground truth only because it
subscribes. ros2_tracing answers this with LTTng tracepoints inside rclcpp; rclpy has
none we can use here, so the nodes stamp their own publications into memory, and each
writes its stamps to one JSON file when it is destroyed (a node's ``destroy_node``:
:func:`dexgrip_ros.nodeutil.run_nodes` calls it on SIGINT, SIGTERM and at the end of a
composed graph). ``dexgrip bench loop`` reads them (:func:`read_traces`).

Tracing is off unless the environment variable ``DEXGRIP_TRACE_DIR`` names a directory
(given to every node process by the bench), and off it costs one attribute test a
stamp. On, a stamp is ``time.monotonic_ns()`` (CLOCK_MONOTONIC: one clock for every
process of the machine, so stamps of different node processes compare) appended to a
list: ≈ 0.2 µs.

The stamps of one stream are ``(tick, t_ns)`` in publication order; a lift's ticks count
up from 0 after each scene reset, so a stream's lifts are its runs of rising ticks
(:func:`split_runs`).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

from dexgrip_ros.errors import UserError

ENV = "DEXGRIP_TRACE_DIR"
FORMAT = "dexgrip-trace/1"


def trace_dir_from_env() -> Path | None:
    """The directory ``DEXGRIP_TRACE_DIR`` names, or None (tracing off); UserError if unusable."""
    value = os.environ.get(ENV, "")
    if not value:
        return None
    path = Path(value)
    if not path.is_dir() or not os.access(path, os.W_OK):
        raise UserError(f"{ENV}={value!r}: not a writable directory (unset it to trace nothing)")
    return path


@contextlib.contextmanager
def tracing(enabled: bool = True) -> Iterator[Path | None]:
    """A fresh temporary directory as ``DEXGRIP_TRACE_DIR`` for the block; its path.

    Nodes built inside the block (composed, or processes started in it, which inherit
    the environment) trace into it; read it with :func:`read_traces` once they are
    destroyed, inside the block (the directory goes with it). The variable's value from
    before is restored. ``enabled`` False: nothing is set, the block gets None.
    """
    if not enabled:
        yield None
        return
    with tempfile.TemporaryDirectory(prefix="dexgrip-trace-") as tdir:
        before = os.environ.get(ENV)
        os.environ[ENV] = tdir
        try:
            yield Path(tdir)
        finally:
            if before is None:
                os.environ.pop(ENV, None)
            else:
                os.environ[ENV] = before


class Tracer:
    """One node's publication stamps, per stream; written by :meth:`flush`."""

    __slots__ = ("node", "directory", "streams")

    def __init__(self, node: str, directory: Path | None = None) -> None:
        self.node = node
        self.directory = trace_dir_from_env() if directory is None else directory
        self.streams: dict[str, list[tuple[int, int]]] = {}

    @property
    def enabled(self) -> bool:
        return self.directory is not None

    def stamp(self, stream: str, tick: int) -> None:
        """Now, as the publication of ``stream``'s message of ``tick``."""
        if self.directory is None:
            return
        t = time.monotonic_ns()
        lst = self.streams.get(stream)
        if lst is None:
            lst = self.streams[stream] = []
        lst.append((int(tick), t))

    def flush(self) -> Path | None:
        """Write the stamps to ``<dir>/<node>-<pid>.json`` (atomically); the path, or None."""
        if self.directory is None or not self.streams:
            return None
        path = self.directory / f"{self.node}-{os.getpid()}.json"
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"format": FORMAT, "node": self.node, "pid": os.getpid(),
                                   "clock": "CLOCK_MONOTONIC ns", "streams": self.streams}))
        os.replace(tmp, path)
        return path


def split_runs(stamps: Iterable[tuple[int, int]]) -> list[dict[int, int]]:
    """A stream's stamps cut where the tick stops rising (a scene reset): one dict per lift."""
    runs: list[dict[int, int]] = []
    last = None
    for tick, t in stamps:
        if last is None or tick <= last:
            runs.append({})
        runs[-1][tick] = t
        last = tick
    return runs


def read_traces(directory: Path) -> dict[str, list[dict[int, float]]]:
    """Every stream of every trace file in ``directory``, cut into lifts.

    ``"node/stream"`` -> its lifts, each ``{tick: seconds}`` (CLOCK_MONOTONIC); UserError
    on a file that is not a trace.
    """
    out: dict[str, list[dict[int, float]]] = {}
    for path in sorted(Path(directory).glob("*.json")):
        try:
            doc = json.loads(path.read_text())
            if doc.get("format") != FORMAT:
                raise ValueError(f"format {doc.get('format')!r}, expected {FORMAT!r}")
            for stream, stamps in doc["streams"].items():
                key = f"{doc['node']}/{stream}"
                if key in out:
                    raise ValueError(f"stream {key} also in another file")
                out[key] = [{k: t * 1e-9 for k, t in run.items()}
                            for run in split_runs((int(k), int(t)) for k, t in stamps)]
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise UserError(f"trace file {path}: unreadable ({exc})") from None
    return out
