"""The lockstep client: drive a lockstep ``sim_node`` tick by tick, as a controller does.

Used by the demo, the benchmarks, the tests and (next) the controller. It publishes
a GripCommand with ``tick == k`` and waits until every named stream has delivered
its message of tick k (by default both digits' taxels and spikes: what a controller
may read; a scorer adds :func:`truth_streams`); tick k+1 is only sent after that, so
the simulator never runs ahead of its readers.

Before tick 0 it waits for *named peers*, not subscriber counts: a readiness probe
(``graph/probe``, answered by every graph node's
:class:`~dexgrip_ros.nodeutil.EndpointReporter`) reports, per endpoint, how many
peers the DDS endpoint has matched and which nodes the graph shows. Every hop the
lift relies on (client → sim_node command, sim_node → afferent_node taxels and
scene resets, sim_node/afferent_node → client streams) must be matched at *both*
ends, by the named nodes. A recorder or ``ros2 topic echo`` on a topic neither helps
nor fools the check; a timeout names what is still missing.

API (``node`` is any rclpy node, ``executor`` an executor that spins it and, when
composed, the peers too)::

    client = LockstepClient(node, executor)          # streams=..., peer_hops=...
    client.reset_scene(request)                      # sim/reset_scene; tick back to 0
    client.wait_ready(timeout=30.0)                  # named peers matched both ways
    msgs = client.step(GripCommand(...))             # tick k; {stream name: message}
    client.received["taxels/thumb"], client.tick, client.tick_s
    scripted_lift(client, spec, samples_per_tick, dt)   # the open-loop lift
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dexgrip_ros import topics
from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.errors import UserError
from dexgrip_ros.msgconv import command_to_msg, from_field
from dexgrip_ros.nodeutil import Endpoint, Spinner, endpoint_status, endpoints_from_msg, node_fqn

SIM_NODE = "sim_node"
AFFERENT_NODE = "afferent_node"
#: Stands for the client's own node in a :class:`Hop`.
CLIENT = ""
PROBE_PERIOD_S = 0.2


class LockstepTimeout(UserError):
    """A peer, a match or a tick's message did not come in time (the text says which)."""


@dataclass(frozen=True)
class Stream:
    """A topic whose message of each tick the client waits for."""

    name: str       # key of LockstepClient.received
    msg_type: type
    topic: str      # relative, resolved in the client's namespace
    source: str     # name of the node publishing it


@dataclass(frozen=True)
class Hop:
    """A topic the lift relies on, from the node ``writer`` to the node ``reader``."""

    topic: str
    writer: str
    reader: str


def taxel_stream(digit: str) -> str:
    """Name of a digit's TaxelArray stream in :attr:`LockstepClient.received`."""
    return f"taxels/{digit}"


def spike_stream(digit: str) -> str:
    """Name of a digit's AfferentSpikes stream in :attr:`LockstepClient.received`."""
    return f"spikes/{digit}"


def taxel_truth_stream(digit: str) -> str:
    """Name of a digit's TaxelGroundTruth stream (scoring only)."""
    return f"truth/taxels/{digit}"


#: Name of the ObjectGroundTruth stream (pose, table contact; scoring only).
OBJECT_TRUTH_STREAM = "truth/object"


def default_streams() -> list[Stream]:
    """What a controller may read: both digits' taxels (sim_node) and spikes."""
    from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray

    out = [Stream(taxel_stream(d), TaxelArray, topics.taxels(d), SIM_NODE) for d in topics.DIGITS]
    out += [Stream(spike_stream(d), AfferentSpikes, topics.spikes(d), AFFERENT_NODE)
            for d in topics.DIGITS]
    return out


def truth_streams() -> list[Stream]:
    """The simulator's ground truth per tick, for scorers (demo, benchmarks, tests) only."""
    from dexgrip_interfaces.msg import ObjectGroundTruth, TaxelGroundTruth

    out = [Stream(taxel_truth_stream(d), TaxelGroundTruth, topics.taxel_truth(d), SIM_NODE)
           for d in topics.DIGITS]
    out.append(Stream(OBJECT_TRUTH_STREAM, ObjectGroundTruth, topics.OBJECT_TRUTH, SIM_NODE))
    return out


def default_peer_hops() -> list[Hop]:
    """The hops between peers: sim_node's taxels and scene resets to afferent_node."""
    hops = [Hop(topics.taxels(d), SIM_NODE, AFFERENT_NODE) for d in topics.DIGITS]
    hops.append(Hop(topics.SCENE_RESET, SIM_NODE, AFFERENT_NODE))
    return hops


class ReadinessProbe:
    """Which hops between named nodes are not matched both ways yet (the readiness probe).

    Publishes probes on ``graph/probe`` (:meth:`probe`), collects every node's
    :class:`~dexgrip_ros.nodeutil.EndpointReporter` answer and checks each
    :class:`Hop` at both ends (:meth:`missing`). Never spins: the owner spins its
    executor (the lockstep client from plain code, the controller node from its
    callbacks). ``hops`` may be changed between checks.
    """

    def __init__(self, node, hops: Sequence[Hop]) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Header

        self.node = node
        self.hops = hops if isinstance(hops, list) else list(hops)   # shared, not copied
        self._probe = node.create_publisher(Header, topics.GRAPH_PROBE, topics.PROBE_QOS)
        self._probes = 0
        self.reports: dict[str, list[Endpoint]] = {}
        node.create_subscription(DiagnosticArray, topics.GRAPH_ENDPOINTS, self._on_report,
                                 topics.PROBE_QOS)
        self.me = node_fqn(node.get_name(), node.get_namespace())

    def _on_report(self, msg) -> None:
        try:
            eps = endpoints_from_msg(msg)
        except UserError as exc:
            self.node.get_logger().warning(f"{exc}: dropped", throttle_duration_sec=1.0)
            return
        # only the named peers' reports are kept: a prober inventing node names must not
        # grow this dict without bound
        if eps and eps[0].node in self._named():
            self.reports[eps[0].node] = eps

    def _named(self) -> set[str]:
        return {self._fqn(n) for hop in self.hops for n in (hop.writer, hop.reader)}

    def probe(self) -> None:
        """Ask every graph node for its endpoints (answers arrive as the owner spins)."""
        from std_msgs.msg import Header

        self._probes += 1
        self._probe.publish(Header(frame_id=f"{self.me}#{self._probes}"))

    def _fqn(self, name: str) -> str:
        return self.me if name == CLIENT else node_fqn(name, self.node.get_namespace())

    def missing(self) -> list[str]:
        """What is not matched yet, one phrase per unmet condition (empty: ready)."""
        local = endpoint_status(self.node)
        out: list[str] = []
        for hop in self.hops:
            topic = self.node.resolve_topic_name(hop.topic)
            writer, reader = self._fqn(hop.writer), self._fqn(hop.reader)
            for owner, kind, other in ((writer, "publisher", reader),
                                       (reader, "subscription", writer)):
                eps = local if owner == self.me else self.reports.get(owner)
                if eps is None:
                    out.append(f"{owner}: no answer to the readiness probe")
                    continue
                e = next((e for e in eps if e.kind == kind and e.topic == topic), None)
                if e is None:
                    out.append(f"{owner} has no {kind} on {topic}")
                elif other not in e.peers:
                    out.append(f"{owner}'s {kind} on {topic} does not see {other}")
                elif not e.all_matched:
                    out.append(f"{owner}'s {kind} on {topic} matched {e.matched} of "
                               f"{len(e.peers)} ({', '.join(e.peers)})")
        return list(dict.fromkeys(out))


class LockstepClient(Spinner):
    """Publishes the grip commands of a lockstep graph and collects its streams."""

    def __init__(self, node, executor, streams: Sequence[Stream] | None = None,
                 peer_hops: Sequence[Hop] | None = None) -> None:
        from dexgrip_interfaces.msg import GripCommand as GripCommandMsg

        super().__init__(executor)
        self.node = node
        self.streams = list(default_streams() if streams is None else streams)
        self.received: dict[str, list] = {s.name: [] for s in self.streams}
        self._tick_done = None   # a Future while step() waits, done when the tick is in
        for s in self.streams:
            node.create_subscription(s.msg_type, s.topic,
                                     lambda msg, name=s.name: self._on_stream(name, msg),
                                     topics.STREAM_QOS)
        self._cmd = node.create_publisher(GripCommandMsg, topics.GRIP_COMMAND,
                                          topics.COMMAND_QOS)
        self.hops = [Hop(topics.GRIP_COMMAND, CLIENT, SIM_NODE)]
        self.hops += [Hop(s.topic, s.source, CLIENT) for s in self.streams]
        self.hops += list(default_peer_hops() if peer_hops is None else peer_hops)
        self.readiness = ReadinessProbe(node, self.hops)
        self.me = self.readiness.me
        self.ready = False
        self.tick = 0
        self.tick_s: list[float] = []   # wall time of each step, publish to last message

    def _on_stream(self, name: str, msg) -> None:
        self.received[name].append(msg)
        done = self._tick_done
        if done is not None and not done.done() and all(
                len(m) > self.tick for m in self.received.values()):
            done.set_result(True)

    # -- readiness (the shared ReadinessProbe) --------------------------------------
    @property
    def reports(self) -> dict[str, list[Endpoint]]:
        return self.readiness.reports

    def missing(self) -> list[str]:
        """What still keeps tick 0 back, one phrase per unmet condition (empty: ready)."""
        return self.readiness.missing()

    def wait_ready(self, timeout: float = 30.0) -> None:
        """Probe until every hop is matched both ways by its named nodes; else raise."""
        deadline = time.monotonic() + timeout
        while True:
            missing = self.missing()
            if not missing:
                self.ready = True
                return
            if time.monotonic() >= deadline:
                raise LockstepTimeout(f"lockstep: not ready after {timeout:g} s: "
                                      + "; ".join(missing))
            self.readiness.probe()
            self.spin_until(lambda: False, min(PROBE_PERIOD_S, deadline - time.monotonic()))

    # -- scene and ticks -----------------------------------------------------------
    def reset_scene(self, request, timeout: float = 30.0):
        """Call ``sim/reset_scene`` (re-sent if unanswered: a reset is idempotent).

        Returns the response; on success the tick count and the streams start over.
        """
        from dexgrip_interfaces.srv import ResetScene

        client = self.node.create_client(ResetScene, topics.RESET_SCENE_SRV)
        try:
            res = self.call(client, request, timeout, resend_s=2.0)
        finally:
            self.node.destroy_client(client)
        if res.success:
            self.tick = 0
            self.tick_s.clear()
            for msgs in self.received.values():
                msgs.clear()   # in place: callers may hold these lists
        return res

    def _stalled(self, k: int, timeout: float) -> str:
        """One line naming the nodes whose streams have not delivered tick ``k``."""
        late: dict[str, list[str]] = {}
        for s in self.streams:
            if len(self.received[s.name]) <= k:
                late.setdefault(s.source, []).append(s.name)
        if not late:     # the last one came in as the wait ended
            return f"lockstep: tick {k} complete only after {timeout:g} s"
        return (f"lockstep: tick {k} not complete after {timeout:g} s: no message of tick {k} "
                "from " + "; ".join(f"{node} ({', '.join(names)})"
                                    for node, names in late.items()))

    def step(self, command: GripCommand, timeout: float = 20.0) -> dict:
        """Run tick ``self.tick`` with ``command``; its message of every stream.

        Tick 0 first waits for the peers (:meth:`wait_ready`). After a
        :class:`LockstepTimeout` the same tick may be stepped again: a tick whose
        messages came in late is returned without a second command.
        """
        if not self.ready:
            self.wait_ready()
        from rclpy.task import Future

        k = self.tick
        msg = command_to_msg(command, k)
        received = self.received
        # Wait on a future the stream callbacks complete: the executor then returns
        # to Python once per tick, not once per message.
        self._tick_done = done = Future()
        t0 = time.perf_counter()
        if all(len(m) > k for m in received.values()):
            # Retried after a timeout and the tick came in late (a peer stopped, then
            # resumed): the simulator has run it, a second command would be ignored.
            done.set_result(True)
        else:
            self._cmd.publish(msg)
            self.executor.spin_until_future_complete(done, timeout_sec=timeout)
        self._tick_done = None
        if not done.done():
            raise LockstepTimeout(self._stalled(k, timeout))
        self.tick_s.append(time.perf_counter() - t0)
        out = {name: msgs[k] for name, msgs in received.items()}
        for name, m in out.items():
            if getattr(m, "tick", k) != k:
                raise LockstepTimeout(f"lockstep: {name} sent tick {m.tick} for tick {k}")
        self.tick += 1
        return out


def scene_request(material: str = "wood", mass_kg: float = 0.2, seed: int = 0):
    """The ResetScene request for the standard box of ``material``, and its spec.

    One spec, sent through :func:`~dexgrip_ros.msgconv.spec_to_msg` (which the
    simulator's ``spec_from_msg`` turns back into it): the lift is scripted for
    exactly the object the simulator spawns. UserError on an unknown material or
    an invalid mass.
    """
    from dexgrip_interfaces.srv import ResetScene

    from dexgrip_ros.core.materials import load_materials
    from dexgrip_ros.core.objects import ObjectSpec
    from dexgrip_ros.msgconv import spec_to_msg

    materials = load_materials()
    spec = ObjectSpec.from_dict({"material": material, "mass_kg": mass_kg,
                                 "visual_id": f"{material}_block"}, materials)
    return ResetScene.Request(seed=seed, spec=spec_to_msg(spec, materials)), spec


def tick_summary(tick_s: Sequence[float]) -> dict:
    """Median, p99 and max of per-tick wall times, in ms."""
    ms = np.asarray(tick_s, float) * 1e3
    if ms.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "max": float("nan"), "ticks": 0}
    return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)),
            "max": float(ms.max()), "ticks": int(ms.size)}


def scripted_lift(client: LockstepClient, spec, samples_per_tick: int, dt: float,
                  ticks: int | None = None, show_progress: bool = True) -> int:
    """Drive the scripted lift (``control/scripted.py``) tick by tick; returns the ticks run.

    ``ticks`` cuts the lift short (default: the whole profile, to ``T_END``).
    """
    from dexgrip_ros.cliutil import progress
    from dexgrip_ros.control.scripted import T_END, lift_command

    total = int(round(T_END / (samples_per_tick * dt)))
    ticks = total if ticks is None else min(int(ticks), total)
    steps = progress(range(ticks), total=ticks, desc="lift") if show_progress else range(ticks)
    for k in steps:
        client.step(lift_command(k * samples_per_tick * dt, spec))
    return ticks


def lift_outcome(received: dict) -> dict:
    """What a lockstep lift produced, to compare runs: height, spikes per class, taxel sums.

    ``lift_height_mm`` from the object's ground-truth pose (when its stream was
    collected); ``spikes`` per afferent class over both
    digits; ``taxel_sum_n`` per digit and field (normal, shear x, shear y) over every
    sample of the lift.
    """
    from dexgrip_ros.afferents.params import CLASS_NAMES

    z = np.array([m.pose.position.z for m in received.get(OBJECT_TRUTH_STREAM, [])])
    counts = np.zeros(len(CLASS_NAMES), int)
    sums: dict[str, dict[str, float]] = {}
    for d in topics.DIGITS:
        for m in received.get(spike_stream(d), []):
            cls = from_field(m.unit_class, np.uint8)
            np.add.at(counts, cls[from_field(m.spike_unit, np.uint32)], 1)
        msgs = received.get(taxel_stream(d), [])
        sums[d] = {f: float(sum(from_field(getattr(m, f), np.float32).astype(float).sum()
                                for m in msgs))
                   for f in ("normal_n", "shear_x_n", "shear_y_n")}
    return {"lift_height_mm": float((z.max() - z[0]) * 1e3) if z.size else float("nan"),
            "spikes": {CLASS_NAMES[c]: int(counts[c]) for c in CLASS_NAMES},
            "taxel_sum_n": sums}
