"""``dexgrip launch``: bring up the node graph, supervise it, stop it in order.

ros2 launch is not installable from PyPI, so this is the project's launcher
(``launch/dexgrip.launch.py`` is the same graph for ``ros2 launch`` users).
Each node runs in its own process, exactly as ``python -m dexgrip_ros.<node>``
would run it, with:

- one parameters file in the ROS ``ros__parameters`` format (``--params``,
  default ``config/graph.yaml``), passed to every node as ``--params-file``;
- ``--nodes`` to start a subset, ``--domain-id`` to pick the DDS domain;
- ``--composed`` to run the graph's nodes in one process on one executor
  (``python -m dexgrip_ros.compose``; twice as fast a lockstep tick), the
  recorder still apart;
- ``--record DIR`` to start ``recorder_node`` first and stop it last, so the bag
  holds everything the graph said and is closed complete;
- every line a node prints streamed with its name in front (and, with
  ``--log-dir``, written to ``DIR/<node>.log``);
- a node that exits is reported with its exit code, and restarted when
  ``--respawn`` is given (at most ``--respawn-max`` times);
- on Ctrl-C or SIGTERM the nodes are stopped one by one in :data:`STOP_ORDER`
  (sources of data first, so downstream nodes drain; the recorder last), each
  with SIGINT, then SIGTERM and SIGKILL if it does not exit in time.

Children run in their own session (a terminal's Ctrl-C reaches only the
launcher, which then stops them in order) and ask the kernel to send them
SIGTERM if the launcher dies (``PR_SET_PDEATHSIG``), so even a SIGKILLed
launcher leaves no orphan behind.

The process supervision here is plain Python (no rclpy), tested on its own.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

from dexgrip_ros.cliutil import bounded
from dexgrip_ros.errors import UserError
from dexgrip_ros.nodes import GRAPH, RECORDER, NodeEntry, graph_entries

#: Stop order: the controller (which commands every tick) first, then the simulator
#: (the source of every stream), so the nodes downstream of it drain their queues;
#: then the consumers; the memory after its clients; the recorder last, so it
#: records the others' last messages.
STOP_ORDER: tuple[str, ...] = ("controller_node", "sim_node", "afferent_node", "estimator_node",
                               "memory_node", "recorder_node")
#: The name the launcher gives the one process of a ``--composed`` graph.
COMPOSED = "graph"

#: ROS 2 domain ids: 0-232 are valid (rmw: the DDS port formula); 0-101 are safe
#: on every platform (higher ones collide with ephemeral ports on Linux).
DOMAIN_ID_MAX = 232

STOP_GRACE_S = 10.0        # SIGINT → exit, per node (the recorder closes its bag)
TERM_GRACE_S = 3.0         # then SIGTERM → exit, then SIGKILL
RESPAWN_DELAY_S = 1.0      # wait before restarting a node that exited
POLL_S = 0.1               # supervision period

#: Run a node's module as ``__main__`` after asking the kernel for SIGTERM when
#: the launcher (our parent) dies; exit at once if it died before that. A stop
#: (SIGINT) while the module is still being imported, before the node handles signals
#: itself (a slow start under load), is a clean exit, not a KeyboardInterrupt traceback.
#: SIGINT gets Python's handler even if the launcher was started with it ignored (a
#: shell's background job, `nohup ... &`, passes SIG_IGN on through exec): the stop's
#: SIGINT would otherwise do nothing and each node wait out STOP_GRACE_S for SIGTERM.
_CHILD_BOOT = (
    "import ctypes, os, runpy, signal, sys\n"
    "ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG\n"
    "if os.getppid() != int(sys.argv[1]): sys.exit(0)\n"
    "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
    "sys.argv = [sys.argv[2]] + sys.argv[3:]\n"
    "try:\n"
    "    runpy.run_module(sys.argv[0], run_name='__main__', alter_sys=True)\n"
    "except KeyboardInterrupt:\n"
    "    sys.exit(0)\n"
)


def default_params_path() -> Path:
    """The package's ``config/graph.yaml``."""
    from dexgrip_ros.paths import config_dir

    path = config_dir() / "graph.yaml"
    if not path.is_file():
        raise UserError(f"default parameters file not found: {path}")
    return path


def read_params_file(path: Path) -> dict[str, dict[str, Any]]:
    """Read and check a ROS 2 parameters file: ``{node: {ros__parameters: {...}}}``.

    Node keys may be names, ``/namespace/name`` or the ``/**`` wildcard, as rcl
    accepts them. Returns node key → parameter mapping; UserError with one line
    for anything rcl would reject.
    """
    import yaml

    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"params file not found: {path}") from None
    except OSError as exc:
        raise UserError(f"cannot read params file {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise UserError(f"params file {path} is not UTF-8 text") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise UserError(f"params file {path} is not valid YAML{where}") from None
    if not isinstance(doc, dict) or not doc:
        raise UserError(f"params file {path} must map node names to 'ros__parameters'")
    out: dict[str, dict[str, Any]] = {}
    for node, body in doc.items():
        if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
            raise UserError(f"params file {path}: '{node}' needs a 'ros__parameters' mapping")
        problem = _mixed_sequence(body["ros__parameters"])
        if problem:
            raise UserError(f"params file {path}: '{node}': {problem} (rcl wants every item "
                            "of a list of one type)")
        out[str(node)] = body["ros__parameters"]
    return out


def _scalar_kind(v: Any) -> str:
    # bool before int (a bool is an int in Python, not in rcl); 1 and 1.0 differ for rcl
    return ("bool" if isinstance(v, bool) else "integer" if isinstance(v, int)
            else "double" if isinstance(v, float) else "string" if isinstance(v, str)
            else type(v).__name__)


def _mixed_sequence(params: Any, prefix: str = "") -> str | None:
    """The first parameter whose list mixes item types ('a.b: integer and string')."""
    for key, value in params.items() if isinstance(params, dict) else ():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            found = _mixed_sequence(value, f"{name}.")
            if found:
                return found
        elif isinstance(value, list) and value:
            kinds = list(dict.fromkeys(_scalar_kind(v) for v in value))
            if len(kinds) > 1:
                return f"{name[:80]} mixes {' and '.join(kinds[:3])}"
    return None


def select_nodes(names: Sequence[str] | None, record: bool) -> list[NodeEntry]:
    """The entries to start, in start order (the recorder first when recording)."""
    return ([RECORDER] if record else []) + graph_entries(names)


class Child:
    """One supervised node process and the thread that streams its output."""

    def __init__(self, entry: NodeEntry, argv: list[str], env: dict[str, str],
                 out: Callable[[str], None], log_dir: Path | None) -> None:
        self.entry = entry
        self.argv = argv
        self.env = env
        self.out = out
        self.log_dir = log_dir
        self.restarts = 0
        self.proc: subprocess.Popen | None = None
        self._reader: threading.Thread | None = None
        self.reported = False

    @property
    def name(self) -> str:
        return self.entry.name

    def start(self) -> None:
        cmd = [sys.executable, "-c", _CHILD_BOOT, str(os.getpid()), self.entry.module, *self.argv]
        self.proc = subprocess.Popen(cmd, env=self.env, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        self.reported = False
        log = None
        if self.log_dir is not None:
            log = open(self.log_dir / f"{self.name}.log", "a", encoding="utf-8")  # noqa: SIM115
        self._reader = threading.Thread(target=self._stream, args=(self.proc.stdout, log),
                                        name=f"log-{self.name}", daemon=True)
        self._reader.start()

    def _stream(self, pipe: IO[bytes], log: IO[str] | None) -> None:
        prefix = f"[{self.name}] "
        try:
            for raw in pipe:
                line = raw.decode("utf-8", errors="replace").rstrip("\n")
                self.out(prefix + line)
                if log is not None:
                    log.write(line + "\n")
                    log.flush()
        finally:
            pipe.close()
            if log is not None:
                log.close()

    def poll(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def stop(self, grace_s: float = STOP_GRACE_S) -> int | None:
        """SIGINT, then SIGTERM, then SIGKILL; returns the exit code."""
        if self.proc is None:
            return None
        for sig, wait in ((signal.SIGINT, grace_s), (signal.SIGTERM, TERM_GRACE_S),
                          (signal.SIGKILL, TERM_GRACE_S)):
            if self.proc.poll() is not None:
                break
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        code = self.proc.wait()
        if self._reader is not None:
            self._reader.join(2.0)
        return code


class Launcher:
    """Starts the chosen nodes, reports and restarts exits, stops them in order."""

    def __init__(self, nodes: list[NodeEntry], params: Path | None = None,
                 record_dir: Path | None = None, domain_id: int | None = None,
                 respawn: bool = False, respawn_max: int = 3, log_dir: Path | None = None,
                 log_level: str | None = None, out: Callable[[str], None] | None = None,
                 composed: bool = False) -> None:
        self.out = out or _print_line
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        if domain_id is not None:
            env["ROS_DOMAIN_ID"] = str(domain_id)
        env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
        self.respawn, self.respawn_max = respawn, respawn_max
        if log_dir is not None:
            log_dir.mkdir(parents=True, exist_ok=True)
        self.children: list[Child] = []
        if composed:    # the graph's nodes as one process; the recorder stays apart
            graph = [e for e in nodes if e is not RECORDER]
            nodes = [e for e in nodes if e is RECORDER] + [NodeEntry(
                COMPOSED, "dexgrip_ros.compose", "")]
        for entry in nodes:
            argv = ["--nodes", ",".join(e.name for e in graph)] if entry.name == COMPOSED \
                else []
            argv += ["--ros-args"]
            if params is not None:
                argv += ["--params-file", str(params)]
            if entry is RECORDER and record_dir is not None:
                # rcl reads a -p value as YAML: quoted, "2026" stays a path, "a #1" whole
                argv += ["-p", f"output:={json.dumps(str(record_dir))}"]
            if log_level:
                argv += ["--log-level", log_level]
            self.children.append(Child(entry, argv, env, self.out, log_dir))
        self._stop_requested = threading.Event()
        self._respawn_at: dict[str, float] = {}

    def request_stop(self, *_: Any) -> None:
        """Signal handler: ask the supervision loop to shut the graph down."""
        self._stop_requested.set()

    def start(self) -> None:
        for child in self.children:
            child.start()
            self.out(f"[launch] started {child.name} (pid {child.proc.pid})")

    def supervise_once(self, now: float | None = None) -> None:
        """Report exits; restart the ones due for a respawn."""
        now = time.monotonic() if now is None else now
        for child in self.children:
            code = child.poll()
            if code is None or child.reported and child.name not in self._respawn_at:
                continue
            if not child.reported:
                child.reported = True
                self.out(f"[launch] {child.name} exited with code {code}")
                if self.respawn and child.restarts < self.respawn_max:
                    self._respawn_at[child.name] = now + RESPAWN_DELAY_S
                elif self.respawn:
                    self.out(f"[launch] {child.name}: not restarted again "
                             f"({child.restarts} restarts, --respawn-max {self.respawn_max})")
            due = self._respawn_at.get(child.name)
            if due is not None and now >= due:
                del self._respawn_at[child.name]
                child.restarts += 1
                child.start()
                self.out(f"[launch] restarted {child.name} (pid {child.proc.pid}, "
                         f"restart {child.restarts} of {self.respawn_max})")

    def alive(self) -> list[str]:
        return [c.name for c in self.children if c.poll() is None]

    def shutdown(self) -> dict[str, int | None]:
        """Stop every node in :data:`STOP_ORDER`; returns each node's exit code."""
        order = sorted(self.children, key=lambda c: STOP_ORDER.index(c.name)
                       if c.name in STOP_ORDER else -1)     # (the composed graph first)
        codes: dict[str, int | None] = {}
        for child in order:
            was_running = child.poll() is None
            codes[child.name] = child.stop()
            if was_running:
                self.out(f"[launch] stopped {child.name} (exit code {codes[child.name]})")
        return codes

    def run(self) -> int:
        """Start, supervise until Ctrl-C / SIGTERM (or every node is gone), stop."""
        previous = {s: signal.signal(s, self.request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            self.start()
            while not self._stop_requested.wait(POLL_S):
                self.supervise_once()
                if not self.alive() and not self._respawn_at:
                    self.out("[launch] every node has exited")
                    break
            stopped_by_signal = self._stop_requested.is_set()
        finally:
            self.shutdown()
            for s, handler in previous.items():
                signal.signal(s, handler)
        return 0 if stopped_by_signal else 1


_print_lock = threading.Lock()


def _print_line(line: str) -> None:
    with _print_lock:
        print(line, flush=True)


# ------------------------------------------------------------------- the CLI
def _node_list(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected comma-separated node names")
    return names


def register_command(sub: argparse._SubParsersAction) -> None:
    """Add the ``launch`` sub-command (the graph part's cli registers it)."""
    p = sub.add_parser("launch",
                       help="bring up the node graph: one process per node, or --composed",
                       description="Bring up the node graph, supervise it, stop it in order "
                                   "(the recorder last).")
    p.add_argument("--nodes", type=_node_list, default=None, metavar="A,B",
                   help="start only these nodes (known: "
                        + ", ".join(e.name for e in GRAPH) + ")")
    p.add_argument("--params", type=Path, default=None, metavar="FILE",
                   help="ROS 2 parameters file (node: {ros__parameters: ...}); "
                        "default: the package's config/graph.yaml")
    p.add_argument("--record", type=Path, default=None, metavar="DIR",
                   help="record every topic to a bag directory DIR (recorder_node)")
    p.add_argument("--domain-id", type=bounded(int, 0, DOMAIN_ID_MAX), default=None, metavar="N",
                   help="ROS_DOMAIN_ID for the graph (default: the environment's)")
    p.add_argument("--composed", action="store_true",
                   help="run the graph's nodes in one process on one executor")
    p.add_argument("--respawn", action="store_true", help="restart nodes that exit")
    p.add_argument("--respawn-max", type=int, default=3, metavar="N",
                   help="restart a node at most N times (default 3)")
    p.add_argument("--log-dir", type=Path, default=None, metavar="DIR",
                   help="also write each node's output to DIR/<node>.log")
    p.add_argument("--log-level", choices=("debug", "info", "warn", "error", "fatal"),
                   default=None, help="ROS log level of every node")
    p.set_defaults(func=_launch)


def _launch(args: argparse.Namespace) -> int:
    params = args.params or default_params_path()
    read_params_file(params)          # one clear line now, not one per node later
    if args.respawn_max < 0:
        raise UserError(f"--respawn-max must be >= 0, got {args.respawn_max}")
    if args.record is not None:
        _check_record_dir(args.record)
    nodes = select_nodes(args.nodes, record=args.record is not None)
    if args.log_dir is not None:
        try:
            args.log_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"cannot create --log-dir {args.log_dir}: {exc.strerror}") from None
        if not os.access(args.log_dir, os.W_OK):
            raise UserError(f"--log-dir {args.log_dir} is not writable")
    launcher = Launcher(nodes, params=params, record_dir=args.record, domain_id=args.domain_id,
                        respawn=args.respawn, respawn_max=args.respawn_max,
                        log_dir=args.log_dir, log_level=args.log_level,
                        composed=args.composed)
    if args.log_dir is not None:
        for child in launcher.children:
            log = args.log_dir / f"{child.name}.log"
            if log.exists() and not log.is_file():
                raise UserError(f"--log-dir {args.log_dir}: {log.name} is not a file")
    return launcher.run()


def _check_record_dir(path: Path) -> None:
    if path.exists():
        raise UserError(f"--record {path} exists already (a bag is never overwritten)")
    parent = path.resolve().parent
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise UserError(f"--record {path}: cannot create it in {parent}")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m dexgrip_ros.launch``: the same as ``dexgrip launch``."""
    from dexgrip_ros.cli import main as cli_main

    return cli_main(["launch", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    raise SystemExit(main())
