"""estimator_node: the slipping share every tick and the friction of each grasp, per digit.

Subscribes, per digit, to ``tactile/<digit>/taxels`` (TaxelArray, from sim_node) and
``tactile/<digit>/spikes`` (AfferentSpikes, from afferent_node); publishes
``estimation/<digit>/slip`` (SlipEstimate, one per tick: the share, the taxels in
contact, the onset flag) and ``estimation/<digit>/friction`` (FrictionEstimate, once
per grasp, at the tick that ends the preload's friction window). A latched
``sim/scene_reset`` starts a new scene.

The node only translates: the estimation is :class:`dexgrip_ros.estimation.online.OnlineEstimators`
(the in-loop slip network and the in-grasp friction network, docs/ESTIMATION.md),
the same core the in-process closed loop runs. It reads what a real hand has: taxel
forces and afferent spikes, never ``sim/ground_truth``. The friction window is timed
from the taxels with the controller's own contact test (``control/preload.py``), so
no request is needed; see docs/ARCHITECTURE.md.

Bad input (a malformed message, a unit table the model cannot read, a unit table
changing mid-scene, ticks going backwards) is dropped with a throttled warning and
counted; the node keeps running. A missing, corrupt or mismatched model file stops
the node at start with one line: it never publishes estimates from a wrong model.

Parameters
----------
  ``slip_model`` (str, at start): loop slip model file; '' = the committed
  ``models/slip-loop.pt``.
  ``friction_model`` (str, at start): in-grasp friction model; '' = the committed
  ``models/friction-grasp.pt`` (no friction estimates if it is not installed),
  ``none`` = no friction estimates.
  ``onset_threshold`` (float): the slip alarm's threshold (an onset is the share
  reaching it after a rise, estimation/loop.py ``alarm_series``); 0 = the threshold
  stored with the slip model (chosen on its training lifts).

"""

from __future__ import annotations

from dexgrip_interfaces.msg import AfferentSpikes, FrictionEstimate, SlipEstimate, TaxelArray
from rclpy.node import Node
from std_msgs.msg import Header

from dexgrip_ros import topics
from dexgrip_ros.core import estimates
from dexgrip_ros.core.sensing import repair_dead_taxels
from dexgrip_ros.errors import UserError
from dexgrip_ros.msgconv import (
    MessageCache,
    friction_to_msg,
    seconds,
    slip_to_msg,
    spikes_from_msg,
    spikes_msg_from_cdr,
    taxel_array_from_cdr,
    taxels_from_msg,
)
from dexgrip_ros.nodeutil import (
    EndpointReporter,
    ParameterValidator,
    float_param,
    plain_param,
    run_node,
)
from dexgrip_ros.tracing import Tracer

NO_MODEL = "none"


def _threshold_problem(value) -> str | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return f"must be a number, got {value!r}"
    if not 0.0 <= v < 1.0:        # NaN fails too
        return f"must be in [0, 1) (0 = the model's own), got {v!r}"
    return None


class EstimatorNode(Node):
    """Runs the slip and friction estimators on each digit's taxels and spikes."""

    NAME = "estimator_node"

    def __init__(self, **kwargs) -> None:
        # kwargs go to rclpy's Node (context, parameter_overrides, namespace, ...).
        #: publication stamps for `dexgrip bench loop` (off unless DEXGRIP_TRACE_DIR is set)
        self.tracer = Tracer(self.NAME)
        super().__init__(self.NAME, **kwargs)
        self.declare_parameter("slip_model", "", plain_param(
            "loop slip model file ('' = the committed models/slip-loop.pt)", read_only=True))
        self.declare_parameter("friction_model", "", plain_param(
            "in-grasp friction model file ('' = the committed models/friction-grasp.pt, "
            f"'{NO_MODEL}' = no friction estimates)", read_only=True))
        self.declare_parameter("onset_threshold", 0.0, float_param(
            "slip share whose rising crossing is an onset (0 = the model's own)", 0.0, 1.0))
        ParameterValidator(self, {"onset_threshold": _threshold_problem})
        self.add_post_set_parameters_callback(lambda _: self._apply_threshold())
        from dexgrip_ros.estimation.online import OnlineEstimators

        slip = str(self.get_parameter("slip_model").value) or None
        fric = str(self.get_parameter("friction_model").value)
        friction_model = False if fric == NO_MODEL else (fric or None)
        try:
            #: the estimation core (models loaded and checked here: a bad file stops the node)
            self.core = OnlineEstimators(slip, friction_model, self._threshold())
        except UserError:
            self.destroy_node()
            raise
        if not self.core.friction_enabled:
            why = "disabled" if fric == NO_MODEL else "no in-grasp model installed"
            self.get_logger().warning(f"friction estimates off ({why})")
        self.rejected = 0
        #: messages the estimation core raised an unexpected error on (a bug, not bad
        #: input): logged and counted, the node goes on (the controller's stream watchdog
        #: sees the missing estimates), and the next scene reset clears the core's state
        self.faults = 0
        self._lost_reported = 0
        self._msgs = MessageCache()     # each digit's SlipEstimate, refilled per tick
        self._slip_pub = {d: self.create_publisher(SlipEstimate, topics.slip_estimate(d),
                                                   topics.STREAM_QOS) for d in topics.DIGITS}
        self._friction_pub = {d: self.create_publisher(FrictionEstimate,
                                                       topics.friction_estimate(d),
                                                       topics.COMMAND_QOS)
                              for d in topics.DIGITS}
        for d in topics.DIGITS:
            self.create_subscription(TaxelArray, topics.taxels(d),   # raw: read in place
                                     lambda raw, d=d: self._on_bytes(
                                         taxel_array_from_cdr, "taxel message", d, raw,
                                         self._on_taxels),
                                     topics.STREAM_QOS, raw=True)
            self.create_subscription(AfferentSpikes, topics.spikes(d),   # raw: in place
                                     lambda raw, d=d: self._on_bytes(
                                         spikes_msg_from_cdr, "spike message", d, raw,
                                         self._on_spikes),
                                     topics.STREAM_QOS, raw=True)
        self.create_subscription(Header, topics.SCENE_RESET, self._on_reset, topics.LATCHED_QOS)
        EndpointReporter(self)

    # -- parameters --------------------------------------------------------------
    def _threshold(self) -> float | None:
        v = float(self.get_parameter("onset_threshold").value)
        return v if v > 0.0 else None

    def _apply_threshold(self) -> None:
        self.core.set_threshold(self._threshold())

    # -- streams -------------------------------------------------------------------
    def _drop(self, digit: str, what: str, exc: Exception) -> None:
        self.rejected += 1
        self.get_logger().warning(f"{digit}: {what} dropped: {exc}", throttle_duration_sec=1.0)

    def _fault(self, digit: str, what: str, exc: Exception) -> None:
        self.faults += 1
        self.get_logger().error(
            f"{digit}: {what} dropped: the estimator raised {type(exc).__name__}: {exc} "
            "(a bug: please report it; estimates resume after the next scene reset)",
            throttle_duration_sec=1.0)

    def _on_bytes(self, read, what: str, digit: str, raw: bytes, handle) -> None:
        """A raw subscription's message: read (``read(raw)``) and handed on, or dropped."""
        try:
            msg = read(raw)
        except UserError as exc:
            self._drop(digit, what, exc)
            return
        handle(digit, msg)

    def _on_taxels(self, digit: str, msg: TaxelArray) -> None:
        try:
            if msg.digit != digit:
                raise UserError(f"message for digit '{msg.digit}' on the {digit} topic")
            out = self.core.add_taxels(repair_dead_taxels(taxels_from_msg(msg)))
        except UserError as exc:
            self._drop(digit, "taxel message", exc)
            return
        except Exception as exc:  # noqa: BLE001 - a core bug must not take the node down
            self._fault(digit, "taxel message", exc)
            return
        self._publish(out)

    def _on_spikes(self, digit: str, msg: AfferentSpikes) -> None:
        try:
            d, units, block = spikes_from_msg(msg)
            if d != digit:
                raise UserError(f"message for digit '{d}' on the {digit} topic")
            out = self.core.add_spikes(d, units, block)
        except UserError as exc:
            self._drop(digit, "spike message", exc)
            return
        except Exception as exc:  # noqa: BLE001 - a core bug must not take the node down
            self._fault(digit, "spike message", exc)
            return
        self._publish(out)

    def _publish(self, out: list) -> None:
        if self.core.lost != self._lost_reported:
            self._lost_reported = self.core.lost
            self.get_logger().warning(
                f"{self.core.lost} tick(s) of a digit never completed since the scene reset "
                "(a stream's message lost?): no estimate for them", throttle_duration_sec=1.0)
        for est in out:
            if isinstance(est, estimates.FrictionEstimate):
                self._friction_pub[est.digit].publish(friction_to_msg(est))
                self.get_logger().info(f"{est.digit}: friction {est.mu:.3f} at tick {est.tick}")
            else:
                self._slip_pub[est.digit].publish(
                    slip_to_msg(est, self._msgs.get(est.digit, SlipEstimate)))
                self.tracer.stamp(f"slip/{est.digit}", est.tick)

    def _on_reset(self, msg: Header) -> None:
        self.core.reset()
        self.core.lost = self._lost_reported = 0
        self.get_logger().info(f"scene reset at t = {seconds(msg.stamp):.3f} s")

    def destroy_node(self) -> None:
        """Write the tick trace (when tracing), then go."""
        self.tracer.flush()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run dexgrip_ros estimator_node``."""
    return run_node(EstimatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
