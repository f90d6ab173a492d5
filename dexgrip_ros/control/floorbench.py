"""``dexgrip bench floor``: the closed loop's latency floor, the graph with no work in it.

The lift graph's per-tick chain (sim_node -> afferent_node -> estimator_node ->
controller_node -> sim_node) rebuilt from *relays*: nodes with the real nodes' names,
topics, message types, QoS (:mod:`dexgrip_ros.topics`), subscriptions and publishers
(the same fan-out: both digits' 43 kB TaxelArray go to afferent, estimator, controller
and the client), spun by the same executor (:func:`~dexgrip_ros.nodeutil.make_executor`)
and run one process per node (``split``: sim in one process, the other three in another;
``composed``: all on one executor in this process), but computing nothing.
Each relay republishes messages of the real sizes, built once at start-up
(:func:`prebuilt`; sizes from a real lift of the 0.2 kg plastic box: 19 x 19 taxels x
10 samples, 772 afferent units and the median 27 spikes a message), as soon as the
inputs of a tick are in, exactly as the real node waits for them:

* sim relay: on the GripCommand of tick k, tick k's TaxelArray and WrenchStamped per
  digit, then their TaxelGroundTruth and the ObjectGroundTruth (lockstep);
* afferent relay: on a digit's TaxelArray, that digit's AfferentSpikes;
* estimator relay: on a digit's TaxelArray and AfferentSpikes of one tick, its
  SlipEstimate;
* controller relay: on both digits' TaxelArray, WrenchStamped, AfferentSpikes and
  SlipEstimate of tick k, the GraspState of tick k and the GripCommand of tick k+1.

The relays stamp their publications as the real nodes do (:mod:`dexgrip_ros.tracing`;
``observer`` ``trace``, the default: the bench client takes only the GraspState it counts
the ticks with), or the bench client stamps arrivals with the lift client's own
subscriptions (``client``: :func:`dexgrip_ros.liftgraph.client_streams`, raw for taxels
and spikes); the figures come from :func:`dexgrip_ros.control.loopbench.latencies` and
its statistics, so they compare one to one with ``dexgrip bench loop``. The run is started by a
``floor/start`` message to the controller relay (which then sends tick 0's command,
as controller_node does when a goal starts); the first ``warmup`` ticks are left out
of the figures.

``burn_ms`` (``--burn``) makes a relay spin a busy loop of that much CPU time
(``time.thread_time``) per tick before it publishes (afferent and estimator: half per
digit message): the real nodes' computation without their code, to show what CPU
contention on the machine's cores adds to the floor.

Not modelled: memory_node (idle during a lift), the Lift action (goal, feedback every
5 ticks, result) and the parameter services the lift client calls between lifts.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from rclpy.node import Node

from dexgrip_ros import topics
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.errors import UserError

#: The relays by the name of the node each stands for, in start order.
RELAYS = ("sim_node", "afferent_node", "estimator_node", "controller_node")
#: Topic on which the client starts a run (std_msgs/Header, frame_id: the ticks).
START = "floor/start"
#: A real lift's message shapes (docs/BENCHMARKS.md, "Closed loop (issue 10)").
ROWS = COLS = 19
SAMPLES = 10
UNITS = 772
SPIKES = 27


def burn(seconds: float) -> None:
    """Spin until this thread has used ``seconds`` of CPU time (not wall time)."""
    if seconds <= 0.0:
        return
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def prebuilt(digit: str, samples: int = SAMPLES) -> dict[str, Any]:
    """One digit's messages of the real sizes (values arbitrary, sizes exact).

    ``samples``: samples per TaxelArray and TaxelGroundTruth (the real 10: 43 kB).
    """
    from dexgrip_interfaces.msg import AfferentSpikes, SlipEstimate, TaxelArray, TaxelGroundTruth
    from geometry_msgs.msg import WrenchStamped

    n = ROWS * COLS * samples
    rng = np.random.default_rng(len(digit))
    field = lambda: rng.random(n).astype(np.float32)   # noqa: E731
    tax = TaxelArray(digit=digit, rows=ROWS, cols=COLS, pitch_m=1e-3, sample_period_s=1e-3,
                     num_samples=samples)
    tax.header.frame_id = f"{digit}_pad"
    tax.normal_n, tax.shear_x_n, tax.shear_y_n = field(), field(), field()
    spk = AfferentSpikes(digit=digit, bin_width_s=1e-3, num_bins=SAMPLES)
    spk.unit_class = (np.arange(UNITS) % 4).astype(np.uint8)
    spk.unit_x_m = rng.random(UNITS).astype(np.float32)
    spk.unit_y_m = rng.random(UNITS).astype(np.float32)
    spk.spike_unit = rng.integers(0, UNITS, SPIKES).astype(np.uint32)
    spk.spike_bin = rng.integers(0, SAMPLES, SPIKES).astype(np.uint32)
    truth = TaxelGroundTruth(digit=digit, rows=ROWS, cols=COLS, sample_period_s=1e-3,
                             num_samples=samples)
    truth.contact = np.ones(n, np.uint8)
    truth.slipping = np.zeros(n, np.uint8)
    truth.slip_share = np.zeros(samples, np.float32)
    truth.contact_normal_n = truth.tangential_x_n = truth.tangential_y_n = np.zeros(samples)
    spk.header.frame_id = f"{digit}_pad"
    wrench = WrenchStamped()
    wrench.header.frame_id = "world"
    slip = SlipEstimate(digit=digit, slip_share=0.1, contact_taxels=100)
    slip.header.frame_id = f"{digit}_pad"
    truth.header.frame_id = f"{digit}_pad"
    return {"taxels": tax, "spikes": spk, "truth": truth, "wrench": wrench, "slip": slip}


def prebuilt_shared() -> dict[str, Any]:
    """The messages of a tick that are not per digit: command, state, object truth."""
    from dexgrip_interfaces.msg import GraspState, GripCommand, ObjectGroundTruth

    obj = ObjectGroundTruth(mass_kg=0.2)
    obj.header.frame_id = "world"
    return {"command": GripCommand(grip_force_n=1.0, load_force_thumb_n=0.5,
                                   load_force_finger_n=0.5),
            "state": GraspState(phase="hold", grip_force_n=1.0, load_force_thumb_n=0.5,
                                load_force_finger_n=0.5, force_ratio_thumb=2.0,
                                force_ratio_finger=2.0, estimated_weight_n=1.96),
            "object_truth": obj}


def message_bytes(samples: int = SAMPLES) -> dict[str, int]:
    """Serialised size of each prebuilt message (a digit's and the shared ones)."""
    from rclpy.serialization import serialize_message

    msgs = prebuilt(DIGITS[0], samples) | prebuilt_shared()
    return {k: len(serialize_message(m)) for k, m in msgs.items()}


class _Relay(Node):
    """A relay: the real node's name, a readiness reporter, a ``burn_ms`` parameter."""

    NAME = ""

    def __init__(self, **kwargs) -> None:
        from dexgrip_ros.nodeutil import EndpointReporter, float_param, int_param
        from dexgrip_ros.tracing import Tracer

        #: publication stamps, as the real node's (off unless DEXGRIP_TRACE_DIR is set)
        self.tracer = Tracer(self.NAME)
        super().__init__(self.NAME, **kwargs)
        self.declare_parameter("burn_ms", 0.0, float_param(
            "CPU time burnt per tick before publishing", 0.0, 1000.0, unit="ms"))
        self.declare_parameter("samples", SAMPLES, int_param(
            "samples per TaxelArray (the real lift's 10: 43 kB)", 1, 100))
        self.burn_s = float(self.get_parameter("burn_ms").value) * 1e-3
        self.msgs = {d: prebuilt(d, int(self.get_parameter("samples").value)) for d in DIGITS}
        EndpointReporter(self)

    def sub(self, msg_type, topic: str, cb, qos=topics.STREAM_QOS) -> None:
        self.create_subscription(msg_type, topic, cb, qos)

    def destroy_node(self) -> None:
        self.tracer.flush()
        super().destroy_node()


class SimRelay(_Relay):
    """sim_node's stand-in: publishes tick k's streams on tick k's GripCommand."""

    NAME = "sim_node"

    def __init__(self, **kwargs) -> None:
        from dexgrip_interfaces.msg import (
            GripCommand,
            ObjectGroundTruth,
            TaxelArray,
            TaxelGroundTruth,
        )
        from geometry_msgs.msg import WrenchStamped
        from std_msgs.msg import Header

        super().__init__(**kwargs)
        q = topics.STREAM_QOS
        self.pub_taxels = {d: self.create_publisher(TaxelArray, topics.taxels(d), q)
                           for d in DIGITS}
        self.pub_wrench = {d: self.create_publisher(WrenchStamped, topics.wrench(d), q)
                           for d in DIGITS}
        self.pub_truth = {d: self.create_publisher(TaxelGroundTruth, topics.taxel_truth(d), q)
                          for d in DIGITS}
        self.pub_object = self.create_publisher(ObjectGroundTruth, topics.OBJECT_TRUTH, q)
        self.pub_reset = self.create_publisher(Header, topics.SCENE_RESET, topics.LATCHED_QOS)
        self.object_truth = prebuilt_shared()["object_truth"]
        self.sub(GripCommand, topics.GRIP_COMMAND, self._on_command, topics.COMMAND_QOS)
        self.tick = 0
        self.ignored = 0

    def _on_command(self, msg) -> None:
        if msg.tick != self.tick:          # as sim_node in lockstep: not the tick it waits for
            self.ignored += 1
            return
        burn(self.burn_s)
        k = self.tick
        for d in DIGITS:
            m = self.msgs[d]
            m["taxels"].tick = k
            self.tracer.stamp(f"taxels/{d}", k)
            self.pub_taxels[d].publish(m["taxels"])
            self.pub_wrench[d].publish(m["wrench"])
        for d in DIGITS:
            if self.pub_truth[d].get_subscription_count() > 0:
                self.msgs[d]["truth"].tick = k
                self.pub_truth[d].publish(self.msgs[d]["truth"])
        if self.pub_object.get_subscription_count() > 0:
            self.object_truth.tick = k
            self.pub_object.publish(self.object_truth)
        self.tick += 1


class AfferentRelay(_Relay):
    """afferent_node's stand-in: a digit's AfferentSpikes on each of its TaxelArray."""

    NAME = "afferent_node"

    def __init__(self, **kwargs) -> None:
        from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray
        from std_msgs.msg import Header

        super().__init__(**kwargs)
        self.pub = {}
        for d in DIGITS:
            self.pub[d] = self.create_publisher(AfferentSpikes, topics.spikes(d),
                                                topics.STREAM_QOS)
            self.sub(TaxelArray, topics.taxels(d), lambda m, d=d: self._on_taxels(d, m))
        self.sub(Header, topics.SCENE_RESET, lambda m: None, topics.LATCHED_QOS)

    def _on_taxels(self, d: str, msg) -> None:
        burn(self.burn_s / len(DIGITS))
        self.pub[d].publish(self.msgs[d]["spikes"])
        self.tracer.stamp(f"spikes/{d}", msg.tick)


class EstimatorRelay(_Relay):
    """estimator_node's stand-in: a digit's SlipEstimate once its tick's inputs are in.

    Those are the digit's TaxelArray and AfferentSpikes of the tick (spikes carry no
    tick: the n-th is tick n's, as in the real node's pairing).
    """

    NAME = "estimator_node"

    def __init__(self, **kwargs) -> None:
        from dexgrip_interfaces.msg import (
            AfferentSpikes,
            FrictionEstimate,
            SlipEstimate,
            TaxelArray,
        )
        from std_msgs.msg import Header

        super().__init__(**kwargs)
        self.pub = {d: self.create_publisher(SlipEstimate, topics.slip_estimate(d),
                                             topics.STREAM_QOS) for d in DIGITS}
        self.pub_friction = {d: self.create_publisher(FrictionEstimate,
                                                      topics.friction_estimate(d),
                                                      topics.COMMAND_QOS) for d in DIGITS}
        self.taxel_ticks: dict[str, set[int]] = {d: set() for d in DIGITS}
        self.spikes = dict.fromkeys(DIGITS, 0)
        self.next = dict.fromkeys(DIGITS, 0)
        for d in DIGITS:
            self.sub(TaxelArray, topics.taxels(d), lambda m, d=d: self._on_taxels(d, m))
            self.sub(AfferentSpikes, topics.spikes(d), lambda m, d=d: self._on_spikes(d))
        self.sub(Header, topics.SCENE_RESET, lambda m: None, topics.LATCHED_QOS)

    def _on_taxels(self, d: str, msg) -> None:
        self.taxel_ticks[d].add(int(msg.tick))
        self._advance(d)

    def _on_spikes(self, d: str) -> None:
        self.spikes[d] += 1
        self._advance(d)

    def _advance(self, d: str) -> None:
        k = self.next[d]
        while k in self.taxel_ticks[d] and self.spikes[d] > k:
            self.taxel_ticks[d].discard(k)
            burn(self.burn_s / len(DIGITS))
            slip = self.msgs[d]["slip"]
            slip.tick = k
            self.pub[d].publish(slip)
            self.tracer.stamp(f"slip/{d}", k)
            k = self.next[d] = k + 1


class ControllerRelay(_Relay):
    """controller_node's stand-in: tick k's GraspState and tick k+1's GripCommand.

    Sent once both digits' taxels, wrench, spikes and slip estimate of tick k are in.
    """

    NAME = "controller_node"

    def __init__(self, **kwargs) -> None:
        from dexgrip_interfaces.msg import (
            AfferentSpikes,
            FrictionEstimate,
            GraspState,
            GripCommand,
            ObjectPercept,
            SlipEstimate,
            TaxelArray,
        )
        from geometry_msgs.msg import WrenchStamped
        from std_msgs.msg import Header

        super().__init__(**kwargs)
        q = topics.STREAM_QOS
        self.pub_cmd = self.create_publisher(GripCommand, topics.GRIP_COMMAND, topics.COMMAND_QOS)
        self.pub_state = self.create_publisher(GraspState, topics.GRASP_STATE, q)
        shared = prebuilt_shared()
        self.cmd, self.state = shared["command"], shared["state"]
        self.taxels: dict[str, set[int]] = {d: set() for d in DIGITS}
        self.slip: dict[str, set[int]] = {d: set() for d in DIGITS}
        self.counts = {f"{kind}/{d}": 0 for kind in ("spikes", "wrench") for d in DIGITS}
        self.tick = 0
        self.ticks = 0                       # 0: no run started
        for d in DIGITS:
            self.sub(TaxelArray, topics.taxels(d), lambda m, d=d: self._ticked(self.taxels, d, m))
            self.sub(AfferentSpikes, topics.spikes(d), lambda m, d=d: self._counted("spikes", d))
            self.sub(WrenchStamped, topics.wrench(d), lambda m, d=d: self._counted("wrench", d))
            self.sub(SlipEstimate, topics.slip_estimate(d),
                     lambda m, d=d: self._ticked(self.slip, d, m))
            self.sub(FrictionEstimate, topics.friction_estimate(d), lambda m: None)
        self.sub(ObjectPercept, topics.PERCEPT, lambda m: None, topics.LATCHED_QOS)
        self.sub(Header, START, self._on_start, topics.COMMAND_QOS)

    def _on_start(self, msg) -> None:
        if self.ticks:
            return                       # one run per graph
        self.ticks = int(msg.frame_id)
        self._command(0)

    def _ticked(self, store: dict[str, set[int]], d: str, msg) -> None:
        store[d].add(int(msg.tick))
        self._advance()

    def _counted(self, kind: str, d: str) -> None:
        self.counts[f"{kind}/{d}"] += 1
        self._advance()

    def _complete(self, k: int) -> bool:
        return all(k in self.taxels[d] and k in self.slip[d] and self.counts[f"spikes/{d}"] > k
                   and self.counts[f"wrench/{d}"] > k for d in DIGITS)

    def _advance(self) -> None:
        while 0 <= self.tick < self.ticks and self._complete(self.tick):
            k = self.tick
            burn(self.burn_s)
            last = k + 1 >= self.ticks
            if not last:                 # as controller_node: the command first
                self._command(k + 1)
            self.state.tick = k
            self.pub_state.publish(self.state)
            for d in DIGITS:
                self.taxels[d].discard(k)
                self.slip[d].discard(k)
            if last:
                self.tick = -1           # done: the last tick gets a state, no command
                return

    def _command(self, tick: int) -> None:
        self.cmd.tick = tick
        self.pub_cmd.publish(self.cmd)
        self.tracer.stamp("command", tick)
        self.tick = tick


RELAY_CLASSES: dict[str, type[_Relay]] = {
    c.NAME: c for c in (SimRelay, AfferentRelay, EstimatorRelay, ControllerRelay)}


def relay_hops() -> list:
    """Every (topic, writer, reader) of the relay graph and its client (readiness)."""
    from dexgrip_ros.lockstep import CLIENT, Hop

    hops = [Hop(topics.GRIP_COMMAND, "controller_node", "sim_node"),
            Hop(START, CLIENT, "controller_node")]
    for d in DIGITS:
        hops += [Hop(topics.taxels(d), "sim_node", r)
                 for r in ("afferent_node", "estimator_node", "controller_node")]
        hops += [Hop(topics.wrench(d), "sim_node", "controller_node"),
                 Hop(topics.spikes(d), "afferent_node", "estimator_node"),
                 Hop(topics.spikes(d), "afferent_node", "controller_node"),
                 Hop(topics.slip_estimate(d), "estimator_node", "controller_node")]
    return hops


def parse_burn(text: str | None) -> dict[str, float]:
    """``--burn NODE=MS,...`` -> {node: ms}; UserError naming what is wrong."""
    out: dict[str, float] = {}
    for part in (text or "").split(","):
        part = part.strip()
        if not part:
            continue
        name, sep, value = part.partition("=")
        name = name.strip()
        if not sep or name not in RELAYS:
            raise UserError(f"--burn takes NODE=MS pairs with NODE one of {', '.join(RELAYS)}, "
                            f"got {part!r}")
        try:
            ms = float(value)
        except ValueError:
            ms = float("nan")
        if not 0.0 <= ms <= 1000.0:      # NaN fails too
            raise UserError(f"--burn {name}: CPU ms per tick must be in [0, 1000], got {value!r}")
        out[name] = ms
    return out


#: ``mode`` -> the relays of each process (composed: all in this one).
PROCESS_GROUPS = {"processes": tuple((n,) for n in RELAYS),
                  "split": (("sim_node",), ("afferent_node", "estimator_node",
                                            "controller_node"))}
MODES = ("processes", "split", "composed")


def _specs(burn_ms: Mapping[str, float], samples: int, groups=None) -> list:
    """One NodeSpec per relay (``groups`` None) or per group of relays sharing a process."""
    from dexgrip_ros.compose import NodeSpec

    if groups is None:
        return [NodeSpec(RELAY_CLASSES[n], {"burn_ms": float(burn_ms.get(n, 0.0)),
                                            "samples": int(samples)},
                         args=("--relay", n)) for n in RELAYS]
    burn = ",".join(f"{n}={ms!r}" for n, ms in burn_ms.items())
    return [NodeSpec(RELAY_CLASSES[g[0]], {},
                     args=("--relay", ",".join(g), "--samples", str(int(samples)))
                     + (("--burn", burn) if burn else ())) for g in groups]


def run_floor(mode: str = "processes", ticks: int = 500, warmup: int = 50,
              burn_ms: Mapping[str, float] | None = None, samples: int = SAMPLES,
              ready_timeout_s: float = 60.0, stall_timeout_s: float = 10.0,
              observer: str = "trace") -> dict[str, Any]:
    """One graph of relays up and ``warmup + ticks`` lockstep ticks through it.

    The figures of the last ``ticks``, as :func:`dexgrip_ros.control.loopbench.bench_loop`
    gives them per mode (``observer`` as there: ``trace``, the relays' own publication
    stamps, the client taking only the GraspState it counts the run's ticks with; or
    ``client``, its arrival stamps), and :func:`chain`.
    """
    from dexgrip_ros.control.loopbench import OBSERVERS
    from dexgrip_ros.tracing import read_traces, tracing

    if observer not in OBSERVERS:
        raise UserError(f"observer must be one of {', '.join(OBSERVERS)}, got {observer!r}")
    with tracing(observer == "trace") as tdir:   # read by each relay as it is built
        res, col = _run_floor(mode, ticks, warmup, burn_ms, samples, ready_timeout_s,
                              stall_timeout_s, tdir is not None)
        traces = read_traces(tdir) if tdir is not None else None
    return _figures(res, col, traces, ticks, warmup)


def _run_floor(mode: str, ticks: int, warmup: int, burn_ms, samples: int,
               ready_timeout_s: float, stall_timeout_s: float, traced: bool):
    """Bring the relays up, run the ticks; the run's facts and the client's collector."""
    import rclpy
    from rclpy.context import Context
    from rclpy.task import Future
    from std_msgs.msg import Header

    from dexgrip_ros.compose import NodeProcesses, compose, private_domain
    from dexgrip_ros.liftgraph import _Collector, client_streams
    from dexgrip_ros.lockstep import ReadinessProbe
    from dexgrip_ros.nodeutil import Spinner, make_executor

    if mode not in MODES:
        raise UserError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    burn_ms = dict(burn_ms or {})
    total = warmup + ticks
    private_domain()
    context = Context()
    rclpy.init(context=context)
    procs = composed = node = None
    executor = None
    t0 = time.monotonic()
    try:
        if mode == "composed":
            composed = compose(_specs(burn_ms, samples), context)
            executor = composed.executor
        else:
            procs = NodeProcesses(_specs(burn_ms, samples, PROCESS_GROUPS[mode]
                                         if mode == "split" else None))
            executor = make_executor(context)
        node = Node("lift_client", context=context)
        executor.add_node(node)
        spinner = Spinner(executor)
        col = _Collector()
        done = Future()

        def on_state(tick: int) -> None:
            if tick == total - 1 and not done.done():
                done.set_result(True)
        if traced:        # only what tells the run's progress: one small message a tick
            from dexgrip_interfaces.msg import GraspState

            def state(m) -> None:
                col.put("state", int(m.tick), m, None)
                on_state(int(m.tick))
            node.create_subscription(GraspState, topics.GRASP_STATE, state, topics.STREAM_QOS)
        else:
            client_streams(node, col, timing=True, estimates=True, sensing=False,
                           on_state=on_state)
        readiness = ReadinessProbe(node, relay_hops())
        start = node.create_publisher(Header, START, topics.COMMAND_QOS)
        deadline = time.monotonic() + ready_timeout_s
        while missing := readiness.missing():
            if procs is not None:
                procs.check_alive()
            if time.monotonic() > deadline:
                raise UserError(f"floor graph not ready after {ready_timeout_s:g} s: "
                                + "; ".join(missing))
            readiness.probe()
            spinner.spin_until(lambda: False, 0.2)
        startup = time.monotonic() - t0
        cpu0 = _cpu(procs)
        start.publish(Header(frame_id=str(total)))
        last, seen = time.monotonic(), 0
        while not done.done():
            executor.spin_until_future_complete(done, timeout_sec=0.1)
            n = len(col.by_tick.get("state", {}))
            if n != seen:
                last, seen = time.monotonic(), n
            elif time.monotonic() - last > stall_timeout_s:
                if procs is not None:
                    procs.check_alive()
                raise UserError(f"floor loop stalled at tick {n} of {total} "
                                f"(no GraspState for {stall_timeout_s:g} s)")
        cpu1 = _cpu(procs)
        if not traced:   # the last tick's other streams may still be on their way
            names = ["command", "object_truth"] + [f"{s}/{d}" for d in DIGITS
                                                   for s in ("truth", "slip", "taxels",
                                                             "spikes")]
            spinner.spin_until(lambda: all(len(col.arrival.get(n, {})) >= total
                                           for n in names), 5.0)
    finally:
        if node is not None:
            executor.remove_node(node)
            node.destroy_node()
        if composed is not None:
            composed.close()
        elif executor is not None:
            executor.shutdown()
        if procs is not None:
            procs.close()
        rclpy.try_shutdown(context=context)
    res = {"ticks": ticks, "warmup": warmup, "startup_s": startup,
           "processes": [list(g) for g in PROCESS_GROUPS.get(mode, (RELAYS,))],
           "cpu_ms_per_tick": {_group_name(k, mode): (cpu1[k] - cpu0.get(k, 0.0)) * 1e3 / total
                               for k in cpu1}}
    return res, col


def _figures(res: dict[str, Any], col, traces, ticks: int, warmup: int) -> dict[str, Any]:
    """The run's latency figures and chain check, from the traces or the client's stamps."""
    from dexgrip_ros.control.loopbench import _stats, latencies, traced_lifts

    total = ticks + warmup
    if traces is not None:
        stamps = traced_lifts(traces, 1, estimates=True)[0]
        check = chain_traced(stamps, col, total)
    else:
        stamps = col.arrival
        check = chain(col, total)
    arrival = {name: {k - warmup: t for k, t in v.items() if k >= warmup}
               for name, v in stamps.items()}
    raw = latencies(arrival, ticks, estimates=True)
    wall = float(np.sum(raw["tick"]))
    tick_s = SAMPLES * 1e-3
    return {"latency_ms": _stats(raw["e2e"]),
            "hops_ms": {h: _stats(raw[h]) for h in ("afferent", "estimator", "controller")},
            "tick_ms": _stats(raw["tick"]),
            "real_time_factor": len(raw["tick"]) * tick_s / wall if wall else 0.0,
            **res, "observer": "trace" if traces is not None else "client", "chain": check}


def _group_name(name: str, mode: str) -> str:
    """A process's name in ``cpu_ms_per_tick``: its relays' names joined by '+'."""
    group = next((g for g in PROCESS_GROUPS.get(mode, ()) if g[0] == name), None)
    return "+".join(group) if group else name


def _cpu(procs) -> dict[str, float]:
    t = os.times()
    own = t.user + t.system
    if procs is None:
        return {"graph (composed)": own}
    return procs.cpu_s() | {"lift_client": own}


def chain(col, total: int) -> dict[str, Any]:
    """Whether the relay chain ran tick by tick.

    Every stream's message of every tick reached the client, and the commands (ticks
    0..total-1, tick 0's from the start), states and slip estimates carry their ticks.
    """
    by_tick, arrival = col.by_tick, col.arrival
    every = list(range(total))
    counts = {name: len(arrival.get(name, {})) for name in sorted(arrival)}
    ok = (sorted(by_tick.get("command", {})) == every
          and sorted(by_tick.get("state", {})) == every
          and all(sorted(by_tick.get(f"slip/{d}", {})) == every for d in DIGITS)
          and all(counts.get(f"{s}/{d}") == total for d in DIGITS for s in ("taxels", "spikes")))
    return {"ticks": total, "messages": counts, "every_command_answers_its_tick": ok}


def chain_traced(stamps: dict[str, dict[int, float]], col, total: int) -> dict[str, Any]:
    """:func:`chain` from the relays' trace: every stream published every tick, in order.

    ``stamps`` as :func:`dexgrip_ros.control.loopbench.traced_lifts` gives one run; the
    states are the client's (the one stream it takes).
    """
    every = list(range(total))
    counts = {name: len(v) for name, v in sorted(stamps.items())}
    counts["state"] = len(col.by_tick.get("state", {}))
    ok = (all(sorted(v) == every for v in stamps.values())
          and sorted(col.by_tick.get("state", {})) == every)
    return {"ticks": total, "messages": counts, "every_command_answers_its_tick": ok}


def bench_floor(modes=("processes",), ticks: int = 500, warmup: int = 50,
                burn_ms: Mapping[str, float] | None = None,
                samples: int = SAMPLES, observer: str = "trace") -> dict[str, Any]:
    """The JSON of ``dexgrip bench floor``: per mode, :func:`run_floor`'s figures."""
    out: dict[str, Any] = {"ticks": ticks, "warmup": warmup, "burn_ms": dict(burn_ms or {}),
                           "samples": samples, "message_bytes": message_bytes(samples),
                           "observer": observer, "load_average": list(os.getloadavg())}
    for mode in modes:
        out[mode] = run_floor(mode, ticks, warmup, burn_ms, samples, observer=observer)
    out["load_average_after"] = list(os.getloadavg())
    top = out[modes[-1]]
    out["latency_ms"], out["hops_ms"], out["tick_ms"] = (top["latency_ms"], top["hops_ms"],
                                                         top["tick_ms"])
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m dexgrip_ros.control.floorbench``: relays in this process, one executor.

    Arguments: ``--relay NODE[,NODE...] [--burn NODE=MS,...] [--samples N] [--ros-args
    ...]``. One relay takes its parameters from ``--ros-args`` (a params file); several share
    the process and take ``--burn`` and ``--samples`` (a params file sets every node's).
    """
    from functools import partial

    from rclpy.parameter import Parameter

    from dexgrip_ros.nodeutil import run_nodes

    argv = list(sys.argv if argv is None else argv)
    ros = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    own, rest = argv[1:ros], [argv[0], *argv[ros:]]
    opts = dict(zip(own[::2], own[1::2], strict=False))
    names = [n for n in opts.get("--relay", "").split(",") if n]
    if len(own) % 2 or set(opts) - {"--relay", "--burn", "--samples"} or not names \
            or any(n not in RELAY_CLASSES for n in names):
        print(f"error: --relay NODE[,NODE...] is required (of {', '.join(RELAYS)}), then "
              "optionally --burn NODE=MS,... and --samples N", file=sys.stderr)
        return 2
    try:
        burn = parse_burn(opts.get("--burn"))
        samples = int(opts.get("--samples", SAMPLES))
    except (UserError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if len(names) == 1 and {"--burn", "--samples"}.isdisjoint(opts):
        return run_nodes([RELAY_CLASSES[names[0]]], rest)
    return run_nodes([partial(RELAY_CLASSES[n], parameter_overrides=[
        Parameter("burn_ms", value=float(burn.get(n, 0.0))),
        Parameter("samples", value=samples)]) for n in names], rest)


if __name__ == "__main__":
    raise SystemExit(main())
