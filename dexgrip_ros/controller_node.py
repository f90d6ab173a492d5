"""controller_node: serves the ``Lift`` action by driving the lockstep graph tick by tick.

Action ``controller/lift`` (dexgrip_interfaces/action/Lift). A goal runs one lift of
the object in the current scene with the controller named by the ``controller``
parameter (``phase``: ours; ``fixed_high``, ``fixed_low``, ``oracle``: the baselines,
``control/registry.py``).

The tick protocol (sim_node in lockstep):

1. the goal is checked (height, hold, reach; one goal at a time; a percept, in the
   goal or vision's latest ``vision/percept``) and the graph probed: every hop the
   lift relies on must be matched both ways by its named nodes (the readiness probe
   of :class:`~dexgrip_ros.lockstep.ReadinessProbe`: this node <-> sim_node,
   afferent_node and estimator_node). Memory is asked (``memory/lookup_material``
   for the percept's material, ``memory/get_last_object``); a missing memory_node
   only means no prior. A refused goal ends at once with outcome ``rejected`` and
   the reason (the action status is ABORTED).
2. the controller's command of tick 0 is published on ``grip/command`` with
   ``tick = 0``: the scene must be fresh (the caller resets it with
   ``sim/reset_scene`` before each goal; the node never resets a scene itself, so a
   caller chooses the object, and a goal on a used scene stalls at tick 0 and
   aborts with that reason).
3. tick k is complete when this node has, for each digit, the TaxelArray of tick k
   and the k-th AfferentSpikes and WrenchStamped since the goal began, the
   SlipEstimate of tick k and, at the tick ending the preload's friction window (the
   same contact test as the estimator, :class:`~dexgrip_ros.control.preload.PreloadWindow`),
   the FrictionEstimate of tick k. Then the controller's ``step`` gives the command
   of tick k+1, published at once, with ``controller/state`` (GraspState of tick k)
   and the action's feedback. A message of another tick (stale, or ahead of the
   command: a second or hostile publisher), spikes beyond the tick's count and a
   message for the other digit are dropped (counted in ``dropped``, a throttled
   warning), so a run never holds more than two ticks of messages.
4. when the controller is done, memory is updated (``memory/update_material`` with
   what the lift measured, ``memory/set_last_object``) and the result sent.

Fail-safe: if a tick's messages do not all arrive within ``stall_timeout_s`` (wall
time; tick 0 at least ``FIRST_TICK_S``, for the nodes' first-message set-up), the
controller's ``abort`` gives a safe grip (it never opens the hand; the arm stops),
that command is sent as the next tick when the simulator has run the stalled one, and
the goal aborts with the reason naming the missing streams. A cancel does
the same. The lockstep simulator does not step without a command, so the grip stays
(also when this node dies: test/faults/test_controller_faults.py). The stall bound is
wall time, not a QoS deadline event: a subscription requesting a deadline matches no
publisher that does not offer one (rmw: incompatible QoS), the lockstep streams are
silent between goals and while a tick is computed, and a deadline is fixed when the
subscription is made while ``stall_timeout_s`` applies per goal (docs/ROBUSTNESS.md).

This node never reads ``sim/ground_truth`` (test/nodes/test_ground_truth_isolation.py):
what a baseline is told (the fixed grips the mass, the oracle mass and mu) comes in as
the ``baseline.*`` parameters, set by ``dexgrip lift`` / the suite; ``phase`` ignores them.

Parameters: ``controller``, ``baseline.mass_kg``, ``baseline.mu_static``,
``baseline.mu_dynamic`` (0 = not told), ``stall_timeout_s``, ``graph_timeout_s``,
``memory_timeout_s``, ``require_estimates`` (false: run without estimator_node, the
estimates then read 0 slip and no friction; for baselines and tests of the graph
without estimators), ``require_friction`` (false: do not wait for a FrictionEstimate,
for an estimator without a friction model), ``phase.<constant>`` (every numeric field of
the phase controller's PhaseParams, e.g. ``phase.k_ann``; validated by PhaseParams). All
apply from the next goal.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from dexgrip_interfaces.action import Lift
from dexgrip_interfaces.msg import AfferentSpikes, FrictionEstimate, SlipEstimate, TaxelArray
from dexgrip_interfaces.msg import GraspState as GraspStateMsg
from dexgrip_interfaces.msg import GripCommand as GripCommandMsg
from dexgrip_interfaces.msg import ObjectPercept as ObjectPerceptMsg
from dexgrip_interfaces.srv import GetLastObject, LookupMaterial, SetLastObject, UpdateMaterial
from geometry_msgs.msg import WrenchStamped
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock as RosClock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.task import Future

from dexgrip_ros import topics
from dexgrip_ros.control.api import (
    ABORTED,
    REJECTED,
    DigitSense,
    LiftReport,
    MemoryPrior,
    Observation,
)
from dexgrip_ros.control.baselines import Truth
from dexgrip_ros.control.preload import PreloadWindow
from dexgrip_ros.control.registry import CONTROLLERS, make_controller
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.sensing import ObjectPercept, repair_dead_taxels
from dexgrip_ros.core.state import GraspState
from dexgrip_ros.errors import UserError, echo
from dexgrip_ros.lockstep import AFFERENT_NODE, CLIENT, SIM_NODE, Hop, ReadinessProbe
from dexgrip_ros.msgconv import (
    MessageCache,
    command_to_msg,
    friction_from_msg,
    grasp_state_to_msg,
    last_object_from_msg,
    last_object_to_msg,
    lift_feedback_to_msg,
    lift_goal_from_msg,
    lift_result_to_msg,
    percept_from_msg,
    record_from_msg,
    record_to_msg,
    slip_from_msg,
    slip_msg_from_cdr,
    spikes_from_msg,
    spikes_msg_from_cdr,
    taxel_array_from_cdr,
    taxels_from_msg,
    wrench_from_msg,
    wrench_msg_from_cdr,
)
from dexgrip_ros.nodeutil import (
    EndpointReporter,
    ParameterValidator,
    float_param,
    int_param,
    plain_param,
    run_node,
)
from dexgrip_ros.tracing import Tracer

ESTIMATOR_NODE = "estimator_node"
NEXT_GOAL = "applies from the next goal"
#: Shortest stall bound of tick 0 (s): its messages wait for every node's first-message
#: set-up (afferent populations, estimator state), seconds on a loaded machine.
FIRST_TICK_S = 30.0
#: The action's feedback every this many ticks (50 ms) and at every phase change; the
#: full per-tick state is on controller/state.
FEEDBACK_EVERY = 5
#: Messages of ticks past the one waited for that are kept (none can come in lockstep).
AHEAD_TICKS = 1
#: How long an ended goal's result (and its goal, percept strings included) is kept for
#: a client to fetch (s). rclpy's default, 900 s, let 1000 hostile goals in 6 minutes
#: hold 16 MB (test/fuzz/test_fuzz_controller_node.py); clients ask at once.
RESULT_KEEP_S = 60


def controller_hops(require_estimates: bool) -> list[Hop]:
    """Every hop a lift relies on, this node being :data:`~dexgrip_ros.lockstep.CLIENT`."""
    hops = [Hop(topics.GRIP_COMMAND, CLIENT, SIM_NODE), Hop(topics.SCENE_RESET, SIM_NODE,
                                                             AFFERENT_NODE)]
    for d in DIGITS:
        hops += [Hop(topics.taxels(d), SIM_NODE, CLIENT), Hop(topics.wrench(d), SIM_NODE, CLIENT),
                 Hop(topics.spikes(d), AFFERENT_NODE, CLIENT),
                 Hop(topics.taxels(d), SIM_NODE, AFFERENT_NODE)]
        if require_estimates:
            hops += [Hop(topics.slip_estimate(d), ESTIMATOR_NODE, CLIENT),
                     Hop(topics.friction_estimate(d), ESTIMATOR_NODE, CLIENT),
                     Hop(topics.taxels(d), SIM_NODE, ESTIMATOR_NODE),
                     Hop(topics.spikes(d), AFFERENT_NODE, ESTIMATOR_NODE)]
    return hops


@dataclass
class _Run:
    """One goal's lift in progress."""

    controller: Any
    done: Future
    require_estimates: bool
    require_friction: bool = True
    tick: int = 0
    started: bool = False          # tick 0's command sent (the watchdog runs from then)
    last_progress: float = 0.0
    window: PreloadWindow = field(default_factory=PreloadWindow)
    due: dict[int, bool] = field(default_factory=dict)      # tick -> friction due
    taxels: dict[str, dict[int, Any]] = field(default_factory=dict)
    slip: dict[str, dict[int, Any]] = field(default_factory=dict)
    friction: dict[str, dict[int, Any]] = field(default_factory=dict)
    # spikes and wrenches carry no tick: the n-th message of a digit is tick n's
    spikes: dict[str, dict[int, Any]] = field(default_factory=dict)
    wrench: dict[str, dict[int, Any]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)    # "spikes/<d>", "wrench/<d>"
    decoded: dict[tuple[str, int], Any] = field(default_factory=dict)   # (digit, tick)
    report: LiftReport | None = None
    status: str = "succeed"       # how the goal handle ends: succeed, abort, canceled
    max_slip: float = 0.0
    last_phase: str = ""

    def __post_init__(self) -> None:
        for d in DIGITS:
            self.taxels[d], self.slip[d], self.friction[d] = {}, {}, {}
            self.spikes[d], self.wrench[d] = {}, {}
            self.counts[f"spikes/{d}"] = self.counts[f"wrench/{d}"] = 0


class ControllerNode(Node):
    """Serves ``controller/lift``: one closed-loop lift per goal (module docstring)."""

    NAME = "controller_node"

    def __init__(self, **kwargs) -> None:
        # kwargs go to rclpy's Node (context, parameter_overrides, namespace, ...).
        #: publication stamps for `dexgrip bench loop` (off unless DEXGRIP_TRACE_DIR is set)
        self.tracer = Tracer(self.NAME)
        super().__init__(self.NAME, **kwargs)
        p = self.declare_parameter
        p("controller", "phase", plain_param(
            f"controller of the next goals: {', '.join(CONTROLLERS)}; {NEXT_GOAL}"))
        for name, what in (("mass_kg", "true mass [kg] (fixed grips and oracle)"),
                           ("mu_static", "true static mu (oracle)"),
                           ("mu_dynamic", "true dynamic mu (oracle)")):
            p(f"baseline.{name}", 0.0, float_param(
                f"what a baseline controller is told: the object's {what}, 0 = not told; "
                f"set by the suite, ignored by the phase controller; {NEXT_GOAL}", 0.0, 10.0))
        p("stall_timeout_s", 2.0, float_param(
            "a tick whose messages do not all arrive within this wall time aborts the goal "
            f"(the grip is kept); {NEXT_GOAL}", 0.05, 600.0, unit="s"))
        p("graph_timeout_s", 5.0, float_param(
            f"how long a goal waits for the graph's hops to match before it is rejected; "
            f"{NEXT_GOAL}", 0.0, 600.0, unit="s"))
        p("memory_timeout_s", 2.0, float_param(
            f"longest wait for a memory service answer (none: no prior); {NEXT_GOAL}",
            0.0, 60.0, unit="s"))
        p("require_estimates", True, plain_param(
            "wait for estimator_node's SlipEstimate every tick (false: run without "
            f"estimators); {NEXT_GOAL}"))
        p("require_friction", True, plain_param(
            "also wait for its FrictionEstimate at the tick ending the preload's friction "
            "window (false when the estimator has no friction model: the controller then "
            f"grasps from its prior); {NEXT_GOAL}"))
        checks = {"controller": lambda v: None if v in CONTROLLERS else
                  f"must be one of {', '.join(CONTROLLERS)}, got {v!r}"}
        checks.update(self._declare_phase_params())
        ParameterValidator(self, checks)
        self._run: _Run | None = None
        #: stream messages dropped (wrong digit, a tick not waited for)
        self.dropped = 0
        self._percept: ObjectPercept | None = None
        #: GraspState and GripCommand, one message each, refilled every tick
        self._msgs = MessageCache()
        q = topics.STREAM_QOS
        self._cmd = self.create_publisher(GripCommandMsg, topics.GRIP_COMMAND, topics.COMMAND_QOS)
        self._state = self.create_publisher(GraspStateMsg, topics.GRASP_STATE, q)
        for d in DIGITS:
            # the tick's streams raw, read in place from their CDR bytes (msgconv)
            self.create_subscription(
                TaxelArray, topics.taxels(d), lambda raw, d=d: self._on_bytes(
                    taxel_array_from_cdr, "taxels", d, raw, self._on_taxels), q, raw=True)
            self.create_subscription(
                AfferentSpikes, topics.spikes(d), lambda raw, d=d: self._on_bytes(
                    spikes_msg_from_cdr, "spikes", d, raw, self._on_counted), q, raw=True)
            self.create_subscription(
                WrenchStamped, topics.wrench(d), lambda raw, d=d: self._on_bytes(
                    wrench_msg_from_cdr, "wrench", d, raw, self._on_counted), q, raw=True)
            self.create_subscription(
                SlipEstimate, topics.slip_estimate(d), lambda raw, d=d: self._on_bytes(
                    slip_msg_from_cdr, "slip", d, raw, self._on_estimate), q, raw=True)
            self.create_subscription(FrictionEstimate, topics.friction_estimate(d),
                                     lambda m, d=d: self._on_estimate("friction", d, m), q)
        self.create_subscription(ObjectPerceptMsg, topics.PERCEPT, self._on_percept,
                                 topics.LATCHED_QOS)
        self._memory = {
            "lookup": self.create_client(LookupMaterial, topics.LOOKUP_MATERIAL_SRV),
            "update": self.create_client(UpdateMaterial, topics.UPDATE_MATERIAL_SRV),
            "get_last": self.create_client(GetLastObject, topics.GET_LAST_OBJECT_SRV),
            "set_last": self.create_client(SetLastObject, topics.SET_LAST_OBJECT_SRV)}
        self.readiness = ReadinessProbe(self, controller_hops(True))
        self._steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._watchdog, clock=self._steady)
        #: results of lifts that have ended, by goal, until the goal's execute returns them
        self._results: dict[int, tuple[Lift.Result, str]] = {}
        self._action = ActionServer(self, Lift, topics.LIFT_ACTION,
                                    result_timeout=RESULT_KEEP_S,
                                    execute_callback=self._execute,
                                    handle_accepted_callback=self._accepted,
                                    goal_callback=lambda _: GoalResponse.ACCEPT,
                                    cancel_callback=lambda _: CancelResponse.ACCEPT)
        EndpointReporter(self)
        self.get_logger().info(f"serving {topics.LIFT_ACTION} "
                               f"(controller {self.get_parameter('controller').value})")

    def _declare_phase_params(self) -> dict:
        """``phase.<field>`` for every numeric PhaseParams field (generic: renames follow)."""
        from dexgrip_ros.control.phase import PhaseParams
        from dexgrip_ros.faults import phase_fields, phase_value

        default = PhaseParams()
        checks = {}
        for name, kind in phase_fields().items():
            v = getattr(default, name)
            what = (f"phase controller constant {name} (PhaseParams, docs/CONTROL.md; default "
                    f"{v:g}); {NEXT_GOAL}")
            self.declare_parameter(f"phase.{name}", v, int_param(what, 0, 10**6) if kind is int
                                   else float_param(what))

            def check(value, name=name) -> str | None:
                try:
                    phase_value(name, value)
                except UserError as exc:
                    return str(exc)
                return None
            checks[f"phase.{name}"] = check
        self._phase_names = list(checks)
        return checks

    def _phase_params(self):
        """PhaseParams from the ``phase.*`` parameters (for the next goal)."""
        from dexgrip_ros.control.phase import PhaseParams

        return PhaseParams(**{n.split(".", 1)[1]: self.get_parameter(n).value
                              for n in self._phase_names}).validate()

    # -- streams ---------------------------------------------------------------------
    def _on_percept(self, msg: ObjectPerceptMsg) -> None:
        try:
            self._percept = percept_from_msg(msg)
        except UserError as exc:
            self.get_logger().warning(f"percept dropped: {exc}", throttle_duration_sec=1.0)

    def _on_bytes(self, read, kind: str, digit: str, raw: bytes, handle) -> None:
        """A raw subscription's message: read (``read(raw)``) and handed on, or dropped."""
        if self._run is None:
            return
        try:
            msg = read(raw)
        except UserError as exc:
            self._drop(f"{kind} on the {digit} topic dropped: {exc}")
            return
        if kind == "taxels":
            handle(digit, msg)
        else:
            handle(kind, digit, msg)

    def _on_taxels(self, digit: str, msg: TaxelArray) -> None:
        run = self._run
        if run is None:
            return
        if msg.digit != digit:
            self._drop(f"taxels for {echo(msg.digit)} on the {digit} topic dropped")
            return
        if not self._current(run, int(msg.tick), f"taxels/{digit}"):
            return
        run.taxels[digit][int(msg.tick)] = msg
        self._advance()

    def _on_counted(self, kind: str, digit: str, msg) -> None:
        run = self._run
        if run is None:
            return
        key = f"{kind}/{digit}"
        if kind == "spikes" and msg.digit != digit:
            self._drop(f"spikes for {echo(msg.digit)} on the {digit} topic dropped")
            return
        if not self._current(run, run.counts[key], key):   # ran ahead of the lockstep
            return
        getattr(run, kind)[digit][run.counts[key]] = msg
        run.counts[key] += 1
        self._advance()

    def _on_estimate(self, kind: str, digit: str, msg) -> None:
        run = self._run
        if run is None:
            return
        if msg.digit != digit:
            self._drop(f"{kind} estimate for {echo(msg.digit)} on the {digit} topic dropped")
            return
        if not self._current(run, int(msg.tick), f"{kind}/{digit}"):
            return
        getattr(run, kind)[digit][int(msg.tick)] = msg
        self._advance()

    def _current(self, run: _Run, tick: int, stream: str) -> bool:
        """Whether a message of ``tick`` belongs to the tick being waited for.

        In lockstep no peer can send a tick the controller has not commanded yet, and a
        tick that is complete needs nothing more: whatever else arrives (a duplicate, a
        second publisher, a hostile peer) is dropped, so a run holds at most
        ``AHEAD_TICKS + 1`` ticks of messages however its streams misbehave.
        """
        if run.tick <= tick <= run.tick + AHEAD_TICKS:
            return True
        if tick == run.tick - 1:   # a late estimate the tick did not wait for (a friction
            self.dropped += 1      # estimate off the controller's window): no news
            return False
        self._drop(f"{stream}: message of tick {tick} dropped while waiting for tick {run.tick}")
        return False

    def _drop(self, what: str) -> None:
        self.dropped += 1
        self.get_logger().warning(what, throttle_duration_sec=1.0)

    # -- ticks -----------------------------------------------------------------------
    def _friction_due(self, run: _Run, k: int) -> bool:
        """Whether tick k ends the friction window (taxels of ticks <= k seen in order)."""
        if k not in run.due:
            blocks = {d: self._taxels(run, d, k) for d in DIGITS}
            run.due[k] = run.window.observe(k, blocks)
        return run.due[k]

    @staticmethod
    def _taxels(run: _Run, d: str, k: int):
        """Tick k's taxel block of digit d, decoded once (the window and the observation)."""
        block = run.decoded.get((d, k))
        if block is None:
            block = run.decoded[(d, k)] = repair_dead_taxels(taxels_from_msg(run.taxels[d][k]))
        return block

    def _complete(self, run: _Run, k: int) -> bool:
        """Whether tick k is complete (:meth:`_missing` empty), without naming what is missing.

        Checked on every message of a tick, so it builds no strings.
        """
        for d in DIGITS:
            if k not in run.taxels[d] or k not in run.wrench[d] or k not in run.spikes[d] \
                    or (run.require_estimates and k not in run.slip[d]):
                return False
        if not (run.require_estimates and run.require_friction):
            return True
        try:
            due = self._friction_due(run, k)
        except UserError:
            return False
        return not due or all(k in run.friction[d] for d in DIGITS)

    def _missing(self, run: _Run, k: int) -> list[str]:
        """The streams whose message of tick k has not arrived (empty: tick k complete)."""
        out = []
        for d in DIGITS:
            if k not in run.taxels[d]:
                out.append(f"{SIM_NODE} ({topics.taxels(d)})")
            if k not in run.wrench[d]:
                out.append(f"{SIM_NODE} ({topics.wrench(d)})")
            if k not in run.spikes[d]:
                out.append(f"{AFFERENT_NODE} ({topics.spikes(d)})")
            if run.require_estimates and k not in run.slip[d]:
                out.append(f"{ESTIMATOR_NODE} ({topics.slip_estimate(d)})")
        if out or not (run.require_estimates and run.require_friction):
            return out
        try:
            due = self._friction_due(run, k)
        except UserError as exc:
            return [f"a valid TaxelArray ({exc})"]
        if due:
            out += [f"{ESTIMATOR_NODE} ({topics.friction_estimate(d)})" for d in DIGITS
                    if k not in run.friction[d]]
        return out

    def _observation(self, run: _Run, k: int) -> Observation:
        digits = {}
        friction: dict[str, float] = {}
        for d in DIGITS:
            _, units, block = spikes_from_msg(run.spikes[d][k])
            slip = run.slip[d].get(k)
            est = slip_from_msg(slip) if slip is not None else None
            digits[d] = DigitSense(taxels=self._taxels(run, d, k), units=units,
                                   spikes=block, wrench=wrench_from_msg(run.wrench[d][k]),
                                   slip_share=est.share if est else 0.0,
                                   slip_onset=est.onset if est else False)
            fr = run.friction[d].get(k)
            if fr is not None:
                friction[d] = friction_from_msg(fr).mu
        first = digits[DIGITS[0]].taxels
        t = first.stamp + first.samples * first.sample_period_s
        return Observation(tick=k, t=t, digits=digits, friction=friction)

    def _advance(self) -> None:
        """Step the controller through every complete tick; publish each next command."""
        run = self._run
        while run is not None and not run.done.done() and self._complete(run, run.tick):
            k = run.tick
            try:
                obs = self._observation(run, k)
            except UserError as exc:
                self._stop(run, f"tick {k}: bad message: {exc}")
                return
            try:
                out = run.controller.step(obs)
            except Exception as exc:  # noqa: BLE001 - a controller's bug aborts its goal
                # the node stays up; the grip stays at the controller's safe level
                self.get_logger().error(f"tick {k}: the controller failed: "
                                        f"{type(exc).__name__}: {exc}")
                self._stop(run, f"tick {k}: controller failed ({type(exc).__name__}: {exc})"[:300])
                return
            cmd = out.command
            finished = run.controller.done
            if not finished:
                # the answer first: the simulator's next tick waits on it (with one process
                # per node it runs while this node builds the state); nothing waits on the state
                self._publish_command(run, cmd, k + 1)
            slip = max(s.slip_share for s in obs.digits.values())
            run.max_slip = max(run.max_slip, slip)
            state = GraspState(tick=k, stamp=obs.t, phase=out.phase,
                               grip_force_n=cmd.grip_force_n,
                               load_force_n=(cmd.load_force_thumb_n, cmd.load_force_finger_n),
                               force_ratio=out.force_ratio,
                               estimated_weight_n=out.estimated_weight_n, events=out.events)
            self._state.publish(grasp_state_to_msg(state, self._msgs.get("state",
                                                                          GraspStateMsg)))
            if k % FEEDBACK_EVERY == 0 or out.phase != run.last_phase:
                self._feedback(out.phase, cmd, slip)
            run.last_phase = out.phase
            if finished:
                run.report = run.controller.report()
                run.done.set_result(True)
                return
            for store in (run.taxels, run.slip, run.friction, run.spikes, run.wrench):
                for d in DIGITS:                                   # keep memory flat
                    store[d].pop(k - 1, None)
            for d in DIGITS:
                run.decoded.pop((d, k - 1), None)
            run.due.pop(k - 1, None)

    def _publish_command(self, run: _Run, cmd, tick: int) -> None:
        try:
            msg = command_to_msg(cmd, tick, self._msgs.get("command", GripCommandMsg))
        except UserError as exc:
            self._stop(run, f"controller gave an invalid command for tick {tick}: {exc}")
            return
        self._cmd.publish(msg)
        self.tracer.stamp("command", tick)
        run.tick = tick
        run.last_progress = time.monotonic()

    def _feedback(self, phase: str, cmd, slip: float) -> None:
        handle = getattr(self, "_handle", None)
        if handle is not None:
            handle.publish_feedback(lift_feedback_to_msg(
                phase, cmd.grip_force_n, cmd.load_force_thumb_n + cmd.load_force_finger_n, slip))

    def _stop(self, run: _Run, reason: str, status: str = "abort") -> None:
        """Abort the lift: the controller's safe grip, sent if the simulator can run it."""
        if run.done.done():
            return
        cmd = run.controller.abort(reason)
        k = run.tick
        ran = all(k in run.taxels[d] for d in DIGITS)   # the simulator has run tick k
        if ran:
            try:
                self._cmd.publish(command_to_msg(cmd, k + 1))
            except UserError:
                pass   # the last valid command stays applied
        self.get_logger().warning(f"lift aborted at tick {k}: {reason}")
        run.report = run.controller.report()
        run.status = status
        run.done.set_result(True)

    def _watchdog(self) -> None:
        run = self._run
        if run is None or run.done.done() or not run.started:
            return
        handle = getattr(self, "_handle", None)
        if handle is not None and handle.is_cancel_requested:
            self._stop(run, "canceled", status="canceled")
            return
        limit = float(self.get_parameter("stall_timeout_s").value)
        if run.tick == 0:      # the first tick also builds the afferent populations and
            limit = max(limit, FIRST_TICK_S)   # the estimators' state in every node
        waited = time.monotonic() - run.last_progress
        if waited > limit:
            missing = self._missing(run, run.tick)
            hint = " (was the scene reset before the goal?)" if run.tick == 0 else ""
            self._stop(run, f"streams stalled: no message of tick {run.tick} within "
                            f"{limit:g} s from {'; '.join(missing) or 'nobody'}{hint}")

    # -- goals -----------------------------------------------------------------------
    # A goal runs in two steps, and no coroutine awaits the lift in between: rclpy's
    # EventsExecutor re-queues a task that awaits an unfinished future at once, so an
    # execute callback awaiting the lift's end spun a core at 100 % for the whole lift
    # (2.9 CPU s in 3 s; measured, docs/BENCHMARKS.md). _accepted starts the lift (its
    # awaits are short: the graph check, the memory lookup); when the lift ends,
    # _conclude stores the result and calls the goal's execute, which returns it.
    # The goal's status is "accepted" while the lift runs, "executing" only briefly.
    def _accepted(self, handle) -> None:
        self.executor.create_task(self._begin(handle))

    async def _begin(self, handle) -> None:
        started = time.monotonic()
        try:
            goal, percept = lift_goal_from_msg(handle.request)
            if self._run is not None:
                raise UserError("another goal is running (one lift at a time)")
            percept = percept or self._percept
            if percept is None:
                raise UserError(f"no percept: none in the goal and none on {topics.PERCEPT}")
            controller = self._make_controller()
        except UserError as exc:
            self._finish(handle, self._rejected(handle, str(exc)), "abort")
            return
        require = bool(self.get_parameter("require_estimates").value)
        run = _Run(controller=controller, done=Future(), require_estimates=require,
                   require_friction=bool(self.get_parameter("require_friction").value))
        self._run = run            # claimed: a second goal is now refused
        try:
            problem = await self._graph_ready(require)
            if problem:
                raise UserError(problem)
            prior = await self._prior(percept)
            cmd = controller.start(goal, percept, prior)
        except UserError as exc:
            self._run = None
            self._finish(handle, self._rejected(handle, str(exc)), "abort")
            return
        self._handle = handle
        run.started = True
        run.done.add_done_callback(
            lambda _: self.executor.create_task(self._conclude(handle, run, started)))
        self._publish_command(run, cmd, 0)

    async def _conclude(self, handle, run: _Run, started: float) -> None:
        try:
            report = run.report or LiftReport(outcome=ABORTED, reason="no report")
            report.metrics.setdefault("controller", run.controller.name)
            report.metrics["ticks"] = run.tick + 1
            report.metrics["wall_s"] = time.monotonic() - started
            if run.status == "succeed" and report.outcome != ABORTED:
                await self._remember(report)
            status = run.status if run.status == "canceled" else \
                "succeed" if report.success else "abort"
            self.get_logger().info(f"lift done: {report.outcome}"
                                   + (f" ({report.reason})" if report.reason else ""))
            result = lift_result_to_msg(report)
        finally:
            self._run = None
            self._handle = None
        self._finish(handle, result, status)

    def _finish(self, handle, result: Lift.Result, status: str) -> None:
        """Hand the goal its result: its execute callback returns it at once."""
        self._results[id(handle)] = (result, status)
        handle.execute()

    def _execute(self, handle) -> Lift.Result:
        result, status = self._results.pop(id(handle), (None, "abort"))
        if result is None:     # executed without _finish (not by us): nothing to report
            result = lift_result_to_msg(LiftReport(outcome=ABORTED, reason="no lift ran"))
        if status == "canceled":
            handle.canceled()
        elif status == "succeed":
            handle.succeed()
        else:
            handle.abort()
        return result

    def _rejected(self, handle, reason: str) -> Lift.Result:
        self.get_logger().warning(f"goal rejected: {reason}")
        return lift_result_to_msg(LiftReport(outcome=REJECTED, reason=reason))

    def _make_controller(self):
        gp = self.get_parameter
        name = gp("controller").value
        truth = None
        if name != "phase":   # our controller is told nothing
            vals = [float(gp(f"baseline.{n}").value) for n in ("mass_kg", "mu_static",
                                                               "mu_dynamic")]
            if vals[0] > 0 and (name != "oracle" or all(v > 0 for v in vals)):
                truth = Truth(vals[0], vals[1] or 1.0, vals[2] or 1.0)
        try:
            return make_controller(name, truth,
                                   self._phase_params() if name == "phase" else None)
        except ImportError as exc:
            raise UserError(f"controller '{name}' is not available: {exc}") from None

    async def _sleep(self, seconds: float) -> None:
        fut = Future()
        timer = self.create_timer(max(seconds, 1e-3), lambda: fut.done() or fut.set_result(True),
                                  clock=self._steady)
        try:
            await fut
        finally:
            self.destroy_timer(timer)

    async def _graph_ready(self, require_estimates: bool) -> str | None:
        """None once every hop is matched both ways, else (after the timeout) why not."""
        self.readiness.hops[:] = controller_hops(require_estimates)
        deadline = time.monotonic() + float(self.get_parameter("graph_timeout_s").value)
        while True:
            missing = self.readiness.missing()
            if not missing:
                return None
            if time.monotonic() >= deadline:
                return "graph not ready: " + "; ".join(missing)
            self.readiness.probe()
            await self._sleep(0.1)

    async def _call(self, name: str, request):
        """A memory service's response, or None when it is not there or does not answer."""
        client = self._memory[name]
        timeout = float(self.get_parameter("memory_timeout_s").value)
        if not client.service_is_ready():
            deadline = time.monotonic() + timeout
            while not client.service_is_ready() and time.monotonic() < deadline:
                await self._sleep(0.05)
            if not client.service_is_ready():
                return None
        fut = client.call_async(request)
        waiter = Future()
        fut.add_done_callback(lambda f: waiter.done() or waiter.set_result(True))
        timer = self.create_timer(max(timeout, 1e-3),
                                  lambda: waiter.done() or waiter.set_result(False),
                                  clock=self._steady)
        try:
            await waiter
        finally:
            self.destroy_timer(timer)
        if not fut.done():
            client.remove_pending_request(fut)
            self.get_logger().warning(f"memory: {client.srv_name} did not answer in {timeout:g} s")
            return None
        return fut.result()

    async def _prior(self, percept: ObjectPercept) -> MemoryPrior:
        """What memory knows of the percept's material and the last object."""
        rec = last = None
        if percept.material != "unknown":
            res = await self._call("lookup", LookupMaterial.Request(material=percept.material))
            if res is not None and res.found:
                try:
                    rec = record_from_msg(res.record)
                except UserError as exc:
                    self.get_logger().warning(f"memory record ignored: {exc}")
        res = await self._call("get_last", GetLastObject.Request())
        if res is not None and res.found:
            try:
                last = last_object_from_msg(res.last_object)
            except UserError as exc:
                self.get_logger().warning(f"last object ignored: {exc}")
        return MemoryPrior.from_memory(rec, last)

    async def _remember(self, report: LiftReport) -> None:
        """Fold what the lift measured into memory (nothing for the baselines)."""
        stored: dict[str, Any] = {}
        if report.memory:
            try:
                rec = report.material_record()
                res = await self._call("update", UpdateMaterial.Request(
                    observed=record_to_msg(rec)))
                stored["material"] = bool(res is not None and res.success)
            except (KeyError, TypeError, ValueError, UserError) as exc:
                self.get_logger().warning(f"memory update skipped: {exc}")
        if report.last_object:
            try:
                obj = report.last_object_record()
                res = await self._call("set_last", SetLastObject.Request(
                    last_object=last_object_to_msg(obj)))
                stored["last_object"] = bool(res is not None and res.success)
            except (KeyError, TypeError, ValueError, UserError) as exc:
                self.get_logger().warning(f"last object not stored: {exc}")
        if stored:
            report.metrics["memory_stored"] = stored

    def destroy_node(self) -> None:
        """Write the tick trace (when tracing), then go."""
        self.tracer.flush()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run dexgrip_ros controller_node``."""
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

