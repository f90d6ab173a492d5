"""What every dexgrip node shares: the Jazzy ``main()`` idiom and parameter checks.

Nodes stay thin adapters over the functional core; this module keeps the
boilerplate in one place so each node's ``main()`` is a single call.
"""

from __future__ import annotations

import gc
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.context import Context
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter

from dexgrip_ros import topics
from dexgrip_ros.errors import UserError

# rcl appends C source locations (", at /project/src/...") to its messages.
_RCL_LOCATION = re.compile(r",? at /\S+:\d+")


def rcl_error_line(exc: BaseException) -> str:
    """The first line of an rcl/rclpy error, without C source locations."""
    text = _RCL_LOCATION.sub("", str(exc)).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def check_params_files(argv: Sequence[str]) -> str | None:
    """Check every ``--params-file`` in ``argv``: it exists and is a YAML mapping.

    rcl would report the same problems, but with extra log lines and C source
    locations; checking first gives the user one clear line.
    """
    from dexgrip_ros.launch import read_params_file  # the one loader, the launcher's too

    args = list(argv)
    for i, arg in enumerate(args):
        if arg != "--params-file":
            continue
        if i + 1 >= len(args):
            return "--params-file needs a file name"
        try:
            read_params_file(args[i + 1])
        except UserError as exc:
            return str(exc)
    return None


#: Longest a spinning executor waits before Python gets to run (s).
SPIN_WAKE_S = 0.1


def make_executor(context: Context | None = None) -> Executor:
    """The executor every dexgrip process spins: rclpy's EventsExecutor.

    Why: the default SingleThreadedExecutor rebuilds its wait set in Python on
    every wake-up; py-spy put 20-66 % of the graph's samples there. The events
    executor (``rclpy.experimental``, callbacks queued by rcl in C++) runs our
    nodes' subscriptions, services, timers and event handlers (QoS "matched"
    events are Waitables) at 2-3x less overhead; see docs/BENCHMARKS.md, "Node graph".
    It refuses guard conditions, which no dexgrip node uses. The recorder, whose
    subscriptions are all raw, spins the SingleThreadedExecutor (``recorder_node.main``:
    it failed with a ``SystemError`` in ``spin_once`` here in December 2026); the raw
    TaxelArray and AfferentSpikes subscriptions of the afferent, estimator and controller
    nodes run on this one, composed and one process per node (test/nodes, test/faults).

    ``DEXGRIP_EXECUTOR=single`` in the environment selects the SingleThreadedExecutor
    instead (for comparisons: ``dexgrip bench graph`` under both).
    """
    import os

    if os.environ.get("DEXGRIP_EXECUTOR", "events") == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context)


def spin_interruptibly(executor: Executor, wake_s: float = SPIN_WAKE_S) -> None:
    """Spin ``executor`` until its context shuts down, back in Python every ``wake_s`` s.

    Why: a SIGINT is acted on by Python's handler, which only runs when the main
    thread executes Python code; rclpy wakes its wait set for it, but in the test
    suite a few node stops in a hundred (memory_node after a service call) stayed in
    rcl_wait with the signal pending until it was killed 10 s later. Waking
    periodically makes the stop certain; 10 wake-ups a second cost nothing.
    """
    if not (isinstance(wake_s, (int, float)) and 0.0 < wake_s <= 1.0):
        raise ValueError(f"spin_interruptibly: wake_s must be in (0, 1] s, got {wake_s!r}")
    while executor.context.ok():
        executor.spin_once(timeout_sec=wake_s)


def freeze_startup_objects() -> None:
    """Move every object alive after start-up out of the garbage collector's sight.

    Why: importing rclpy, PyBullet, numba and matplotlib leaves some 10^5-10^6
    long-lived objects; each full (generation-2) collection walks all of them, and
    in one process one such collection took 78-133 ms in the middle of a lift. They
    live as long as the process, so collecting them is wasted work (``gc.freeze``).
    """
    gc.collect()
    gc.freeze()


NodeFactory = Callable[[], Node]


def run_nodes(factories: Sequence[NodeFactory], args: Sequence[str] | None = None,
              executor_factory: Callable[[], Executor] = make_executor) -> int:
    """The Jazzy ``main()`` idiom for one or several nodes sharing one executor.

    ``rclpy.init``; make each node (in order; each factory is called with no
    arguments, so a node class will do); add them all to one executor; spin until
    SIGINT, SIGTERM or an external shutdown; destroy the nodes (in reverse order);
    ``rclpy.try_shutdown``. A node that cannot start (bad parameters, an unusable
    file) raises :class:`UserError` from its constructor: that becomes one line on
    stderr and exit code 1, never a traceback. Bad ROS arguments (for example a
    malformed ``--params-file``) give exit code 2.

    rcl's errors reach Python as ``RuntimeError`` subclasses (rclpy documents its
    calls as raising ``RuntimeError``; the concrete ``RCLError`` type is private).
    """
    argv = list(sys.argv if args is None else args)
    problem = check_params_files(argv)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    try:
        rclpy.init(args=argv)
    except (RuntimeError, ValueError) as exc:
        print(f"error: {rcl_error_line(exc)}", file=sys.stderr)
        return 2
    nodes: list[Node] = []
    executor = None
    code = 0
    try:
        executor = executor_factory()
        for factory in factories:
            node = factory()
            nodes.append(node)
            executor.add_node(node)
        freeze_startup_objects()
        spin_interruptibly(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:
        if not rclpy.ok():
            # SIGINT/SIGTERM shut the context down while a node was being built or a
            # callback ran (rclpy then raises RuntimeError, or ValueError "context is
            # invalid" from a constructor): a clean stop, not an error
            pass
        elif isinstance(exc, (UserError, RuntimeError, ParameterException,
                              NameValidationException)):
            print(f"error: {rcl_error_line(exc)}", file=sys.stderr)
            code = 1
        else:
            raise
    finally:
        for node in reversed(nodes):
            if executor is not None:
                executor.remove_node(node)
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
    return code


def run_node(factory: NodeFactory, args: Sequence[str] | None = None) -> int:
    """:func:`run_nodes` for one node: the body of every node module's ``main()``."""
    return run_nodes([factory], args)


def float_param(description: str, lo: float | None = None, hi: float | None = None,
                read_only: bool = False, unit: str = "") -> ParameterDescriptor:
    """A descriptor for a double parameter, with an inclusive range if given."""
    desc = ParameterDescriptor(description=description + (f" [{unit}]" if unit else ""),
                               read_only=read_only)
    if lo is not None and hi is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi))]
    return desc


def int_param(description: str, lo: int, hi: int, read_only: bool = False) -> ParameterDescriptor:
    """A descriptor for an integer parameter with an inclusive range."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    return desc


def plain_param(description: str, read_only: bool = False) -> ParameterDescriptor:
    """A descriptor without a range (strings, booleans, arrays)."""
    return ParameterDescriptor(description=description, read_only=read_only)


class ParameterValidator:
    """Validate parameter changes with per-name check functions.

    Each check gets the new value and returns an error message or None. The
    same checks run on the values the node starts with (so a bad value in a
    params file stops the node with a clear message) and, through the
    set-parameters callback, on every later change (which is then refused
    and the node keeps its old value).
    """

    def __init__(self, node: Node, checks: dict[str, Callable[[Any], str | None]]) -> None:
        self._checks = checks
        for name, check in checks.items():
            problem = check(node.get_parameter(name).value)
            if problem:
                raise UserError(f"parameter '{name}': {problem}")
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            check = self._checks.get(param.name)
            problem = check(param.value) if check else None
            if problem:
                return SetParametersResult(successful=False,
                                           reason=f"parameter '{param.name}': {problem}")
        return SetParametersResult(successful=True)


class Spinner:
    """Spin an executor from plain code: wait for a condition, call a service.

    For callers that are not themselves spinning nodes: tests, the demo,
    command-line tools.
    """

    def __init__(self, executor) -> None:
        self.executor = executor

    def spin_until(self, cond: Callable[[], bool], timeout: float = 10.0) -> bool:
        """Spin until ``cond()`` holds (True) or ``timeout`` seconds pass (False)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return cond()

    def call(self, client, request, timeout: float = 15.0, resend_s: float | None = 1.0):
        """Call a service and return its response; UserError if there is none.

        A request sent before the server's DDS endpoints have matched the
        client is lost (service requests are volatile), and a server that was
        killed stays visible to ``wait_for_service`` until its lease expires;
        so an unanswered request is sent again every ``resend_s`` seconds.
        Pass ``resend_s=None`` for requests that must not be repeated.
        """
        deadline = time.monotonic() + timeout
        if not client.wait_for_service(timeout_sec=timeout):
            raise UserError(f"service {client.srv_name} is not available")
        while time.monotonic() < deadline:
            future = client.call_async(request)
            wait = deadline - time.monotonic() if resend_s is None else resend_s
            if self.spin_until(future.done, min(wait, deadline - time.monotonic())):
                return future.result()
            client.remove_pending_request(future)
        raise UserError(f"service {client.srv_name} did not answer within {timeout:g} s")


# -- readiness: which endpoints have matched -------------------------------------------

@dataclass(frozen=True)
class Endpoint:
    """One publisher or subscription of a node, and what it has matched.

    ``peers`` are the fully qualified names of the nodes owning the QoS-compatible
    opposite endpoints the node's graph shows on the topic (one entry per endpoint);
    ``matched`` is how many of those the DDS endpoint itself has matched.
    """

    node: str
    kind: str        # "publisher" or "subscription"
    topic: str       # fully qualified
    matched: int
    peers: tuple[str, ...]

    @property
    def all_matched(self) -> bool:
        """True when every peer the graph shows is matched (counts: DDS gives no names)."""
        return self.matched >= len(self.peers)


def node_fqn(name: str, namespace: str) -> str:
    """``/ns/name`` from a node's name and namespace."""
    return namespace.rstrip("/") + "/" + name


_UNREPORTED = ("/parameter_events", "/rosout")


def endpoint_status(node: Node) -> list[Endpoint]:
    """Every publisher and subscription of ``node`` with its matched count and peers.

    Why both sides: a sample published by a volatile writer reaches only readers
    the *writer* has matched, and a reader drops samples of writers it has not
    matched yet; a stream is ready only when both ends have matched each other.
    """
    me = node_fqn(node.get_name(), node.get_namespace())
    skip = set(_UNREPORTED) | {node.resolve_topic_name(t) for t in
                               (topics.GRAPH_PROBE, topics.GRAPH_ENDPOINTS)}
    out = []

    def peers(infos, compatible) -> tuple[str, ...]:
        return tuple(sorted(node_fqn(i.node_name, i.node_namespace) for i in infos
                            if compatible(i.qos_profile)))

    for pub in node.publishers:
        if pub.topic_name in skip:
            continue
        infos = node.get_subscriptions_info_by_topic(pub.topic_name)
        out.append(Endpoint(me, "publisher", pub.topic_name, pub.get_subscription_count(),
                            peers(infos, lambda q, p=pub: qos_matches(p.qos_profile, q))))
    for sub in node.subscriptions:
        if sub.topic_name in skip:
            continue
        infos = node.get_publishers_info_by_topic(sub.topic_name)
        out.append(Endpoint(me, "subscription", sub.topic_name, sub.get_publisher_count(),
                            peers(infos, lambda q, s=sub: qos_matches(q, s.qos_profile))))
    return out


def qos_matches(writer, reader) -> bool:
    """Whether DDS would match a writer and a reader of these QoS profiles.

    Only reliability and durability, the policies dexgrip sets (rclpy's
    ``qos_check_compatible`` misreads the graph's "infinite" deadlines against a
    local profile's "default" ones and calls every pair incompatible).
    """
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    if (writer.reliability == ReliabilityPolicy.BEST_EFFORT
            and reader.reliability == ReliabilityPolicy.RELIABLE):
        return False
    return not (writer.durability == DurabilityPolicy.VOLATILE
                and reader.durability == DurabilityPolicy.TRANSIENT_LOCAL)


def endpoints_to_msg(endpoints: Sequence[Endpoint], probe_id: str):
    """Endpoints → ``diagnostic_msgs/DiagnosticArray`` (one status per endpoint).

    status.name = topic, .message = kind, .hardware_id = owning node, values
    ``matched`` (int) and ``peers`` (comma-separated node names), ``probe`` (the
    probe's ``frame_id`` this answers).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    msg = DiagnosticArray()
    msg.header.frame_id = probe_id
    for e in endpoints:
        msg.status.append(DiagnosticStatus(
            level=DiagnosticStatus.OK, name=e.topic, message=e.kind, hardware_id=e.node,
            values=[KeyValue(key="matched", value=str(e.matched)),
                    KeyValue(key="peers", value=",".join(e.peers))]))
    return msg


def endpoints_from_msg(msg) -> list[Endpoint]:
    """The inverse of :func:`endpoints_to_msg`.

    Raises UserError (one line) on a report that is not one: an entry whose ``matched``
    is not a whole number >= 0, or entries of more than one node (anyone can publish on
    ``graph/endpoints``; a bad report must not take its reader down).
    """
    from dexgrip_ros.errors import UserError

    out = []
    for i, s in enumerate(msg.status):
        values = {kv.key: kv.value for kv in s.values}
        peers = tuple(p for p in values.get("peers", "").split(",") if p)
        matched = values.get("matched", "0")
        if not (matched.isascii() and matched.isdigit()):
            raise UserError(f"endpoints report: status {i} ({s.name!r}): matched "
                            f"{matched[:40]!r} is not a whole number >= 0")
        out.append(Endpoint(s.hardware_id, s.message, s.name, int(matched), peers))
    if len({e.node for e in out}) > 1:
        raise UserError(f"endpoints report: entries of {len({e.node for e in out})} nodes "
                        "(one report is one node's)")
    return out


class EndpointReporter:
    """Answers readiness probes (``graph/probe``) with :func:`endpoint_status`.

    Every graph node (sim, afferent, memory) has one, so a client (the lockstep
    client) can
    check that named peers have matched each other *both ways* before it relies on
    a volatile stream, which a count of subscribers cannot tell (a recorder or a
    ``ros2 topic echo`` counts too). Costs nothing between probes.
    """

    def __init__(self, node: Node) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Header

        self.node = node
        self._pub = node.create_publisher(DiagnosticArray, topics.GRAPH_ENDPOINTS,
                                          topics.PROBE_QOS)
        node.create_subscription(Header, topics.GRAPH_PROBE, self._on_probe, topics.PROBE_QOS)

    def _on_probe(self, msg) -> None:
        self._pub.publish(endpoints_to_msg(endpoint_status(self.node), msg.frame_id))
