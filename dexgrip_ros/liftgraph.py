"""The lift graph: the node graph and a client that sends ``Lift`` goals and scores them.

Memory, sim (lockstep), afferent, estimator and controller nodes; ``dexgrip lift``,
``dexgrip suite``, ``dexgrip bench loop`` and the demo use it.

The graph runs composed (every node in this process on one EventsExecutor, the
default: fastest) or one process per node (``processes=True``, through
:class:`~dexgrip_ros.compose.NodeProcesses`). The client node lives in this process.
Per lift (:meth:`LiftGraph.lift`): the controller's parameters are set (which
controller; what a baseline is told), the scene is reset (``sim/reset_scene``, with the
object and the seed), vision's new percept is awaited and sent in the goal, and the
controller_node drives the lift. The client is the *scorer*: it reads
``sim/ground_truth`` (lockstep.truth_streams' topics) next to the controller's
commands and states and the estimator's estimates, fills a
:class:`~dexgrip_ros.control.scoring.LiftTrace` and scores it. The controller never
sees any of it.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros import topics
from dexgrip_ros.control.api import LiftGoal, LiftReport
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.errors import UserError

CONTROLLER_NODE = "controller_node"
ESTIMATOR_NODE = "estimator_node"


def estimator_available() -> bool:
    """Whether the graph has an estimator_node (nodes.GRAPH)."""
    from dexgrip_ros.nodes import GRAPH

    return any(e.name == ESTIMATOR_NODE for e in GRAPH)


def friction_model_installed() -> bool:
    """Whether estimator_node will publish FrictionEstimates (its default model exists)."""
    from dexgrip_ros.estimation.online import default_friction_model

    return default_friction_model().is_file()


@dataclass
class GraphOptions:
    """How to bring the lift graph up."""

    processes: bool = False
    seed: int = 0
    memory: Path | None = None          # SQLite file; None: a temporary one
    record: Path | None = None          # bag directory (recorder_node); None: no bag
    samples_per_tick: int = 10
    require_estimates: bool | None = None   # None: when the graph has an estimator
    sensing: bool = False               # also collect taxels and spikes (for plots)
    timing: bool = False                # stamp arrivals (bench loop --observer client)
    #: the client subscribes to the tick's streams and scores each lift from the ground
    #: truth; False: it only sends goals and reads results (bench loop's traced runs: the
    #: loop without an observer, so sim_node builds no ground truth either)
    scoring: bool = True
    log_dir: Path | None = None
    stall_timeout_s: float = 5.0
    #: how long the constructor waits for every hop matched and the action server
    ready_timeout_s: float = 90.0
    #: taxel sensor noise (N): the 0.2 mN sensor the slip and friction models were
    #: trained on (as control/closedloop.LoopConfig), not sim_node's 10 nN default
    sensor_noise_n: float = 2e-4
    controller: str = "phase"
    #: a fault condition (dexgrip_ros/faults.py) applied through the nodes' fault.* and
    #: phase.* parameters, and its stale memory pre-seeded into the database
    faults: Any = None


@dataclass
class LiftResult:
    """One lift: the controller's report, the scored trace, what was collected."""

    report: LiftReport
    score: dict[str, Any]
    trace: Any                     # control.scoring.LiftTrace (None when nothing ran)
    ticks: int
    wall_s: float
    streams: dict[str, Any] = field(default_factory=dict)


class _Collector:
    """The client's per-lift message store, by stream and tick."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.by_tick: dict[str, dict[int, Any]] = {}
        self.counted: dict[str, list] = {}
        self.arrival: dict[str, dict[int, float]] = {}

    def put(self, name: str, tick: int, msg, stamp: float | None) -> None:
        self.by_tick.setdefault(name, {})[tick] = msg
        if stamp is not None:
            self.arrival.setdefault(name, {})[tick] = stamp

    def arrived(self, name: str, stamp: float) -> None:
        """The arrival of the next message of a stream that is only timed, not kept."""
        times = self.arrival.setdefault(name, {})
        times[len(times)] = stamp

    def count(self, name: str, msg, stamp: float | None) -> None:
        lst = self.counted.setdefault(name, [])
        if stamp is not None:
            self.arrival.setdefault(name, {})[len(lst)] = stamp
        lst.append(msg)


def client_streams(node, col: _Collector, timing: bool, estimates: bool, sensing: bool,
                   on_state: Callable[[int], None] | None = None) -> list:
    """The lift client's subscriptions to the tick's streams, filling ``col``; their hops.

    GripCommand and GraspState (``on_state`` is called with each state's tick), the
    ground truth, the estimator's estimates (``estimates``) and, with ``sensing``, the
    taxels and spikes (kept); with ``timing`` every message's arrival is stamped
    (``time.perf_counter``) into ``col.arrival``, and without ``sensing`` the taxels and
    spikes are subscribed raw, only to be stamped. ``dexgrip bench loop`` and ``dexgrip
    bench floor`` (control/floorbench.py) stamp through this one function.
    """
    from dexgrip_interfaces.msg import (
        AfferentSpikes,
        FrictionEstimate,
        GraspState,
        GripCommand,
        ObjectGroundTruth,
        SlipEstimate,
        TaxelArray,
        TaxelGroundTruth,
    )

    from dexgrip_ros.lockstep import CLIENT, SIM_NODE, Hop

    q = topics.STREAM_QOS
    hops = []

    def ticked(name, msg_type, topic, source):
        def cb(m, name=name):
            col.put(name, int(m.tick), m, time.perf_counter() if timing else None)
        node.create_subscription(msg_type, topic, cb, q)
        hops.append(Hop(topic, source, CLIENT))

    def counted(name, msg_type, topic, source):
        def cb(m, name=name):
            col.count(name, m, time.perf_counter() if timing else None)
        node.create_subscription(msg_type, topic, cb, q)
        hops.append(Hop(topic, source, CLIENT))

    def arrived(name, msg_type, topic, source):
        # only when each message came (bench loop): a raw subscription, so the
        # stamp costs no deserialisation of the large sensing messages; the n-th
        # message of the lift is tick n's (lockstep: one per tick, from tick 0)
        def cb(_raw, name=name):
            col.arrived(name, time.perf_counter())
        node.create_subscription(msg_type, topic, cb, q, raw=True)
        hops.append(Hop(topic, source, CLIENT))

    ticked("command", GripCommand, topics.GRIP_COMMAND, CONTROLLER_NODE)

    def state(m) -> None:     # one subscription: each message is deserialised once
        tick = int(m.tick)
        col.put("state", tick, m, time.perf_counter() if timing else None)
        if on_state is not None:
            on_state(tick)
    node.create_subscription(GraspState, topics.GRASP_STATE, state, q)
    hops.append(Hop(topics.GRASP_STATE, CONTROLLER_NODE, CLIENT))
    ticked("object_truth", ObjectGroundTruth, topics.OBJECT_TRUTH, SIM_NODE)
    for d in DIGITS:
        ticked(f"truth/{d}", TaxelGroundTruth, topics.taxel_truth(d), SIM_NODE)
        if estimates:
            ticked(f"slip/{d}", SlipEstimate, topics.slip_estimate(d), ESTIMATOR_NODE)
            ticked(f"friction/{d}", FrictionEstimate, topics.friction_estimate(d),
                   ESTIMATOR_NODE)
        if sensing:
            ticked(f"taxels/{d}", TaxelArray, topics.taxels(d), SIM_NODE)
            counted(f"spikes/{d}", AfferentSpikes, topics.spikes(d), "afferent_node")
        elif timing:
            arrived(f"taxels/{d}", TaxelArray, topics.taxels(d), SIM_NODE)
            arrived(f"spikes/{d}", AfferentSpikes, topics.spikes(d), "afferent_node")
    return hops


class LiftGraph:
    """The node graph up once; :meth:`lift` as often as wanted; :meth:`close` at the end."""

    def __init__(self, opts: GraphOptions | None = None) -> None:
        import tempfile

        import rclpy
        from rclpy.context import Context

        from dexgrip_ros.compose import private_domain
        from dexgrip_ros.nodeutil import make_executor

        self.opts = opts = opts or GraphOptions()
        if not opts.scoring and (opts.timing or opts.sensing):
            raise ValueError("GraphOptions: timing and sensing need the scoring client")
        self.require = estimator_available() if opts.require_estimates is None \
            else bool(opts.require_estimates)
        if self.require and not estimator_available():
            raise UserError("the graph has no estimator_node: run without estimates")
        private_domain()
        self._tmp = tempfile.TemporaryDirectory(prefix="dexgrip-lift-")
        self.memory = Path(opts.memory) if opts.memory else Path(self._tmp.name) / "memory.sqlite3"
        if opts.faults is not None and opts.faults.stale_memory is not None:
            from dexgrip_ros.memory import MemoryStore

            with MemoryStore(self.memory) as store:
                opts.faults.seed_memory(store)
        self.context = Context()
        rclpy.init(context=self.context)
        self.composed = None
        self.procs = None
        self.recorder = None
        self.t_start = time.monotonic()
        try:
            if opts.record is not None:
                # its own process either way: it spins the SingleThreadedExecutor (raw
                # subscriptions), and it must stop last to close its bag
                from dexgrip_ros.compose import NodeProcesses, NodeSpec
                from dexgrip_ros.nodes import RECORDER

                self.recorder = NodeProcesses([NodeSpec(RECORDER.load(),
                                                        {"output": str(opts.record)})],
                                              log_dir=opts.log_dir)
            specs = self._specs()
            if opts.processes:
                from dexgrip_ros.compose import NodeProcesses

                self.procs = NodeProcesses(specs, log_dir=opts.log_dir)
                self.executor = make_executor(self.context)
            else:
                from dexgrip_ros.compose import compose

                self.composed = compose(specs, self.context)
                self.executor = self.composed.executor
            self._client_node()
            self.wait_ready(opts.ready_timeout_s)
            if self.recorder is not None:
                self._wait_recording()
        except BaseException:
            self.close()
            raise
        self.startup_s = time.monotonic() - self.t_start

    # -- bring-up ---------------------------------------------------------------------
    def _specs(self) -> list:
        from dexgrip_ros.compose import NodeSpec, node_classes
        o = self.opts
        classes = node_classes()
        params = {
            "memory_node": {"database": str(self.memory)},
            "sim_node": {"lockstep": True, "samples_per_tick": o.samples_per_tick,
                         "seed": o.seed, "sensor_noise_n": o.sensor_noise_n},
            "afferent_node": {"seed": o.seed},
            CONTROLLER_NODE: {"controller": o.controller, "require_estimates": self.require,
                              "require_friction": friction_model_installed(),
                              "stall_timeout_s": o.stall_timeout_s, "graph_timeout_s": 30.0},
        }
        if o.faults is not None:
            for node, values in o.faults.node_params(o.sensor_noise_n).items():
                params.setdefault(node, {}).update(values)
        specs = []
        for name, cls in classes.items():
            if name == ESTIMATOR_NODE and not self.require:
                continue
            specs.append(NodeSpec(cls, params.get(name, {})))
        return specs

    def _client_node(self) -> None:
        from dexgrip_interfaces.action import Lift
        from dexgrip_interfaces.msg import ObjectPercept
        from rclpy.action import ActionClient
        from rclpy.node import Node

        from dexgrip_ros.controller_node import controller_hops
        from dexgrip_ros.lockstep import CLIENT, Hop, ReadinessProbe
        from dexgrip_ros.nodeutil import Spinner

        self.node = Node("lift_client", context=self.context)
        self.executor.add_node(self.node)
        self.spinner = Spinner(self.executor)
        self.col = _Collector()
        self._on_tick: Callable[[int], None] | None = None

        def on_state(tick: int) -> None:
            if self._on_tick is not None:
                self._on_tick(tick)
        hops = client_streams(self.node, self.col, timing=self.opts.timing,
                              estimates=self.require, sensing=self.opts.sensing,
                              on_state=on_state) if self.opts.scoring else []
        self._percepts: list = []
        self._unknown = False
        self.node.create_subscription(ObjectPercept, topics.PERCEPT, self._percepts.append,
                                      topics.LATCHED_QOS)
        # the controller's own hops too, so the first goal finds its graph matched
        for h in controller_hops(self.require):
            hops.append(Hop(h.topic, CONTROLLER_NODE if h.writer == CLIENT else h.writer,
                            CONTROLLER_NODE if h.reader == CLIENT else h.reader))
        self.readiness = ReadinessProbe(self.node, hops)
        self.action = ActionClient(self.node, Lift, topics.LIFT_ACTION)

    def wait_ready(self, timeout: float = 90.0) -> None:
        """Every hop matched both ways and the action server up; else UserError."""
        deadline = time.monotonic() + timeout
        while True:
            if self.procs is not None:
                self.procs.check_alive()
            missing = self.readiness.missing()
            if not missing and self.action.server_is_ready():
                return
            if time.monotonic() >= deadline:
                raise UserError(f"lift graph not ready after {timeout:g} s: "
                                + "; ".join(missing or ["no Lift action server"]))
            self.readiness.probe()
            self.spinner.spin_until(lambda: False, 0.2)

    def _wait_recording(self, timeout: float = 30.0) -> None:
        """Until the recorder subscribes to every stream a lift publishes."""
        names = [topics.GRIP_COMMAND, topics.GRASP_STATE, topics.OBJECT_TRUTH]
        for d in DIGITS:
            names += [topics.taxels(d), topics.spikes(d), topics.wrench(d), topics.taxel_truth(d)]
            if self.require:
                names.append(topics.slip_estimate(d))
        full = [self.node.resolve_topic_name(n) for n in names]

        def recording() -> bool:
            return all(any(i.node_name == "recorder_node" for i in
                           self.node.get_subscriptions_info_by_topic(t)) for t in full)

        if not self.spinner.spin_until(recording, timeout):
            self.recorder.check_alive()
            raise UserError(f"the recorder did not subscribe to every stream in {timeout:g} s")

    # -- one lift ---------------------------------------------------------------------
    def set_params(self, node: str, values: dict[str, Any]) -> None:
        """Set parameters of a graph node through its parameter service (UserError if refused)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                for k, v in values.items()])
        client = self.node.create_client(SetParameters, f"/{node}/set_parameters")
        try:
            res = self.spinner.call(client, req, timeout=15.0, resend_s=2.0)
        finally:
            self.node.destroy_client(client)
        bad = [r.reason for r in res.results if not r.successful]
        if bad:
            raise UserError(f"{node} refused its parameters: {bad[0]}")

    def set_controller(self, name: str, truth=None) -> None:
        """Choose the controller of the next goals and what a baseline is told (truth)."""
        t = truth
        self.set_params(CONTROLLER_NODE, {
            "controller": name, "baseline.mass_kg": float(t.mass_kg) if t else 0.0,
            "baseline.mu_static": float(t.mu_static) if t else 0.0,
            "baseline.mu_dynamic": float(t.mu_dynamic) if t else 0.0})

    def reset(self, spec: ObjectSpec, seed: int):
        """Spawn ``spec`` (sim/reset_scene); vision's new percept (message)."""
        from dexgrip_interfaces.srv import ResetScene

        from dexgrip_ros.core.materials import load_materials
        from dexgrip_ros.msgconv import spec_to_msg

        before = len(self._percepts)
        req = ResetScene.Request(spec=spec_to_msg(spec, load_materials()), seed=int(seed))
        client = self.node.create_client(ResetScene, topics.RESET_SCENE_SRV)
        try:
            res = self.spinner.call(client, req, timeout=30.0, resend_s=2.0)
        finally:
            self.node.destroy_client(client)
        if not res.success:
            raise UserError(f"reset_scene: {res.message}")
        if not self.spinner.spin_until(lambda: len(self._percepts) > before, 10.0):
            raise UserError("no percept after the scene reset")
        return self._percepts[-1]

    def lift(self, spec: ObjectSpec, controller: str | None = None, goal: LiftGoal | None = None,
             seed: int | None = None, truth=None, unknown: bool = False,
             timeout: float = 600.0, on_tick: Callable[[int], None] | None = None
             ) -> LiftResult:
        """Reset the scene to ``spec``, lift it with ``controller``, score the lift.

        ``unknown``: vision does not name the material; ``truth``: what a baseline is
        told; ``on_tick``: called with the tick of each GraspState as it arrives.
        """
        from dexgrip_interfaces.action import Lift

        from dexgrip_ros.msgconv import lift_result_from_msg

        goal = (goal or LiftGoal()).validate()
        self.set_controller(controller or self.opts.controller, truth)
        if unknown != self._unknown:
            self.set_params("sim_node", {"percept.recognize_material": not unknown})
            self._unknown = unknown
        percept_msg = self.reset(spec, self.opts.seed if seed is None else seed)
        self.col.clear()
        msg = Lift.Goal(target_height_m=goal.target_height_m,
                        hold_duration_s=goal.hold_duration_s, percept=percept_msg)
        msg.destination_m.x, msg.destination_m.y = goal.destination_m
        t0 = time.monotonic()
        self._on_tick = on_tick          # called with each GraspState's tick
        send = self.action.send_goal_async(msg)
        if not self.spinner.spin_until(send.done, 30.0):
            raise UserError("controller_node did not answer the goal")
        handle = send.result()
        if not handle.accepted:
            raise UserError("controller_node refused the goal")
        res_f = handle.get_result_async()
        deadline = time.monotonic() + timeout
        while not res_f.done():
            if time.monotonic() > deadline:
                raise UserError(f"the lift did not end within {timeout:g} s")
            if self.procs is not None:
                self.procs.check_alive()
            # the executor's own loop until the result or 0.1 s (not one callback per
            # call: a lift's ~30 messages a tick each came back here, then went in again)
            self.executor.spin_until_future_complete(res_f, timeout_sec=0.1)
        wall = time.monotonic() - t0
        self._on_tick = None
        report = lift_result_from_msg(res_f.result().result)
        ticks = int(report.metrics.get("ticks", 0))
        if not self.opts.scoring:
            return LiftResult(report=report, score={}, trace=None, ticks=ticks, wall_s=wall)
        # the streams of the last tick may still be on their way to this node
        need = ["state", "object_truth"] + [f"truth/{d}" for d in DIGITS]
        self.spinner.spin_until(lambda: all(len(self.col.by_tick.get(n, {})) >= ticks
                                            for n in need), 5.0)
        try:
            from dexgrip_ros.control.scoring import score
        except ImportError:     # the scoring module lands with the phase controller
            score = None
        trace = self.trace(spec, goal, report) if ticks and score else None
        scored = score(trace, spec) if trace is not None and len(trace) else {}
        return LiftResult(report=report, score=scored, trace=trace, ticks=ticks, wall_s=wall,
                          streams=self.col.by_tick | {k: v for k, v in self.col.counted.items()})

    def trace(self, spec: ObjectSpec, goal: LiftGoal, report: LiftReport):
        """The lift's :class:`LiftTrace` from the collected messages, tick by tick."""
        from dexgrip_ros.control.scoring import TraceBuilder
        from dexgrip_ros.msgconv import from_field, pose_from_msg

        c = self.col.by_tick
        states, objs, cmds = c.get("state", {}), c.get("object_truth", {}), c.get("command", {})
        truth = {d: c.get(f"truth/{d}", {}) for d in DIGITS}
        slip = {d: c.get(f"slip/{d}", {}) for d in DIGITS}
        ticks = [k for k in sorted(states) if k in objs and all(k in truth[d] for d in DIGITS)
                 and k in cmds]
        first = objs[ticks[0]] if ticks else None
        mu = (first.mu_static_thumb, first.mu_static_finger) if first else (
            spec.face_materials["thumb"].mu_static, spec.face_materials["finger"].mu_static)
        tb = TraceBuilder(mu_true=mu, mass_kg=first.mass_kg if first else spec.mass,
                          surface_angle_rad=spec.alpha_rad,
                          tick_s=self.opts.samples_per_tick * 1e-3,
                          target_height_m=goal.target_height_m,
                          com_lever_m=abs(spec.com_offset_m[0]))
        fr = {d: c.get(f"friction/{d}", {}) for d in DIGITS}
        est = tuple(next(iter(fr[d].values())).mu if fr[d] else math.nan for d in DIGITS)
        tb.mu_estimate = est
        for k in ticks:
            st, o, cmd = states[k], objs[k], cmds[k]
            pose = pose_from_msg(o.pose)
            tt = [truth[d][k] for d in DIGITS]
            se = [slip[d].get(k) for d in DIGITS]

            def last(values, dtype=np.float64):
                a = from_field(values, dtype)
                return float(a[-1]) if a.size else 0.0

            tb.add(t=(k + 1) * tb.meta["tick_s"], phase=st.phase, grip_force_n=cmd.grip_force_n,
                   load_force_n=(cmd.load_force_thumb_n, cmd.load_force_finger_n),
                   arm_velocity_mps=(cmd.arm_velocity_mps.x, cmd.arm_velocity_mps.y,
                                     cmd.arm_velocity_mps.z),
                   slip_share=tuple(s.slip_share if s else 0.0 for s in se),
                   slip_onset=tuple(bool(s.onset) if s else False for s in se),
                   object_z_m=float(pose.position[2]), table_contact=o.table_contact,
                   true_slip_share=tuple(last(t.slip_share, np.float32) for t in tt),
                   contact_normal_n=tuple(last(t.contact_normal_n) for t in tt),
                   contact_tangential_n=tuple((last(t.tangential_x_n), last(t.tangential_y_n))
                                              for t in tt),
                   events=list(st.events), object_orientation=pose.orientation)
        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        rep = {"outcome": report.outcome, "reason": report.reason,
               "slip_events": report.slip_events,
               "time_to_liftoff_s": num(report.time_to_liftoff_s),
               "estimated_weight_n": num(report.estimated_weight_n)}
        return tb.build(report=rep)

    # -- the end ----------------------------------------------------------------------
    def cpu_s(self) -> dict[str, float]:
        """CPU seconds used so far per node process (processes) or by this process."""
        if self.procs is None:
            t = os.times()
            return {"graph (composed)": t.user + t.system}
        out = self.procs.cpu_s()
        t = os.times()
        out["lift_client"] = t.user + t.system
        return out

    def close(self) -> None:
        import rclpy

        node = getattr(self, "node", None)
        if node is not None:
            self.executor.remove_node(node)
            node.destroy_node()
            self.node = None
        if self.composed is not None:
            self.composed.close()
            self.composed = None
        elif getattr(self, "executor", None) is not None:
            self.executor.shutdown()
        if self.procs is not None:
            self.procs.close()
            self.procs = None
        if self.recorder is not None:     # last: it records the others' last messages
            self.recorder.close()
            self.recorder = None
        rclpy.try_shutdown(context=self.context)
        self._tmp.cleanup()

    def __enter__(self) -> LiftGraph:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
