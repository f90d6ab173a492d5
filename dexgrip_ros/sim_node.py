"""sim_node: the PyBullet gripper world with taxel fingertips, as a ROS node.

Publishes, per control tick of ``samples_per_tick`` physics steps:
  ``tactile/<digit>/taxels``   TaxelArray with every step's taxel forces (sensing)
  ``fingertip/<digit>/wrench`` WrenchStamped, contact wrench at the tick's end
  ``sim/ground_truth/<digit>/taxels``  TaxelGroundTruth: contact and slip flags,
                               slipping share and true contact forces per step
  ``sim/ground_truth/object``  ObjectGroundTruth: pose, table contact, true mu, mass
  ``/clock``                   rosgraph_msgs/Clock, sim time
and, latched on every scene reset, ``vision/percept`` (ObjectPercept: what the
simulated vision module sees) and ``sim/scene_reset`` (std_msgs/Header).
Ground truth is for the recorder, datasets and scoring only (``topics.py``); it and
``/clock`` are built and sent only while a reader is matched (volatile streams: a reader
matched later would not have received them anyway).
Subscribes to ``grip/command`` (GripCommand). Serves ``sim/reset_scene``
(ResetScene) to spawn an object from a specification.

Two modes:
  *lockstep* (``lockstep: true``): tick k runs only when a GripCommand with
  ``tick == k`` arrives, i.e. after the controller has answered tick k-1; tick 0
  waits for the controller's first command. Results then do not depend on CPU
  speed or load.
  *free-running* (default): a timer runs ticks at ``real_time_factor`` times
  real time with the latest command (0 = as fast as possible).

Bad input (a NaN in a command, an invalid object spec, an unknown material)
is rejected with one log line or a failed service response; the node keeps
running with its previous state.

Parameters: the grid, the pad, the rate and the first object's ``object.*`` and
``seed`` apply at start only (read-only; later scenes and seeds come from
``sim/reset_scene``); ``percept.*`` apply from the next scene reset;
``real_time_factor`` is refused in lockstep mode. ``fault.*`` (fault injection,
``dexgrip_ros/faults.py``: dead taxels, a wrong or missing vision material) apply from
the next scene reset. The node's timers run on the
steady clock, so ``use_sim_time:=true`` (set for a whole graph) cannot stall it
on the ``/clock`` it publishes itself.
"""

from __future__ import annotations

import math
import time

import numpy as np
from dexgrip_interfaces.msg import GripCommand as GripCommandMsg
from dexgrip_interfaces.msg import ObjectGroundTruth, ObjectPercept, TaxelArray, TaxelGroundTruth
from dexgrip_interfaces.srv import ResetScene
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RosClock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from dexgrip_ros import topics
from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.materials import load_materials
from dexgrip_ros.core.objects import DEFAULT_MASS_KG, DEFAULT_SIZE_M, ObjectSpec
from dexgrip_ros.core.sensing import ObjectPercept as Percept
from dexgrip_ros.core.sensing import Pose
from dexgrip_ros.core.truth import ObjectTruth
from dexgrip_ros.errors import UserError, echo
from dexgrip_ros.faults import FaultSpec, TaxelFaults
from dexgrip_ros.msgconv import (
    MessageCache,
    command_from_msg,
    object_truth_to_msg,
    percept_to_msg,
    spec_from_msg,
    taxel_truth_to_msg,
    taxels_to_msg,
    to_time,
    wrench_to_msg,
)
from dexgrip_ros.nodeutil import (
    EndpointReporter,
    ParameterValidator,
    float_param,
    int_param,
    plain_param,
    run_node,
)
from dexgrip_ros.sim.skin import SENSOR_NOISE_N, SkinConfig
from dexgrip_ros.sim.ticks import TickSamples
from dexgrip_ros.sim.world import GripperWorld, StepResult, warm_up
from dexgrip_ros.tracing import Tracer

AT_START = "applies at start only; change the scene with sim/reset_scene"
NEXT_SCENE = "applies from the next scene reset"


class SimNode(Node):
    """Steps the world, publishes what the fingertips feel, applies grip commands."""

    NAME = "sim_node"

    def __init__(self, **kwargs) -> None:
        # kwargs go to rclpy's Node (context, parameter_overrides, namespace, ...).
        #: publication stamps for `dexgrip bench loop` (off unless DEXGRIP_TRACE_DIR is set)
        self.tracer = Tracer(self.NAME)
        super().__init__(self.NAME, **kwargs)
        d = SkinConfig()
        p = self.declare_parameter
        p("step_hz", 1000.0, float_param("physics step rate", 500.0, 10000.0, True, "Hz"))
        p("samples_per_tick", 10, int_param("physics steps per control tick and message",
                                            1, 1000, read_only=True))
        p("lockstep", False, plain_param("advance a tick only when the controller answered",
                                        read_only=True))
        p("real_time_factor", 1.0, float_param(
            "free-running speed, 0 = as fast as possible (refused in lockstep mode, where "
            "the controller sets the pace)", 0.0, 1000.0))
        p("lockstep_warn_s", 2.0, float_param("warn when lockstep waits longer than this",
                                              0.1, 3600.0, unit="s"))
        p("rows", d.rows, int_param("taxel rows per pad", 1, 29, read_only=True))
        p("cols", d.cols, int_param("taxel columns per pad", 1, 29, read_only=True))
        p("pitch_m", d.pitch_m, float_param("taxel pitch", 2e-4, 5e-3, True, "m"))
        p("pad_radius_m", d.radius_m, float_param("fingertip pad radius", 1e-3, 0.1, True, "m"))
        p("youngs_modulus_pa", d.E, float_param("pad Young's modulus", 1e3, 1e9, True, "Pa"))
        p("poisson_ratio", d.nu, float_param("pad Poisson ratio", 0.0, 0.5, True))
        p("sensor_noise_n", SENSOR_NOISE_N, float_param(
            "taxel sensor noise per taxel and component (default: the 0.2 mN sensor the "
            "slip and friction models were trained on; 1e-8 = a numerical floor)", 0.0,
            0.01, True, "N"))
        p("seed", 0, int_param(f"seed of the sensor and vision noise; {AT_START}", 0,
                               2**31 - 1, read_only=True))
        p("gui", False, plain_param("open the PyBullet GUI", read_only=True))
        p("materials_file", "", plain_param("material catalogue YAML ('' = the package's)",
                                           read_only=True))
        p("object.material", "plastic", plain_param(f"material of the first object; {AT_START}",
                                                    read_only=True))
        p("object.mass_kg", DEFAULT_MASS_KG, float_param(
            f"mass of the first object (0 = from the density); {AT_START}", 0.0, 10.0,
            read_only=True, unit="kg"))
        p("object.size_m", list(DEFAULT_SIZE_M), plain_param(
            f"first object's box size x, y (grip), z [m]; {AT_START}", read_only=True))
        p("object.surface_angle_deg", 0.0, float_param(
            f"taper of the first object's grip faces; {AT_START}", -30.0, 30.0, read_only=True,
            unit="deg"))
        p("object.visual_id", "", plain_param(
            f"first object's appearance class reported by vision; {AT_START}", read_only=True))
        p("percept.size_noise_m", 0.0, float_param(
            "std of vision's size error; applies from the next scene reset", 0.0, 0.05, unit="m"))
        p("percept.recognize_material", True, plain_param(
            "vision names the material (false: it reports 'unknown'); applies from the next "
            "scene reset"))
        p("fault.dead_taxels", 0.0, float_param(
            f"fault injection: share of each pad's taxels that read 0 force (chosen with "
            f"fault.dead_taxel_seed; dexgrip_ros/faults.py); {NEXT_SCENE}", 0.0, 1.0))
        p("fault.dead_taxel_seed", 0, int_param(
            f"fault injection: seed of the dead taxels' choice; {NEXT_SCENE}", 0, 2**31 - 1))
        p("fault.percept_material", "", plain_param(
            "fault injection: vision names this material instead of the true one ('unknown': "
            f"none; '' = no fault); {NEXT_SCENE}"))
        gp = self.get_parameter
        try:
            skin = SkinConfig(rows=gp("rows").value, cols=gp("cols").value,
                              pitch_m=gp("pitch_m").value, radius_m=gp("pad_radius_m").value,
                              E=gp("youngs_modulus_pa").value,
                              nu=gp("poisson_ratio").value,
                              noise_n=gp("sensor_noise_n").value).validate()
            self.materials = load_materials(gp("materials_file").value or None)
        except (UserError, ValueError) as exc:
            raise UserError(str(exc)) from None
        ParameterValidator(self, {"fault.percept_material": self._check_percept_material})
        self.dt = 1.0 / gp("step_hz").value
        self.n = int(gp("samples_per_tick").value)
        self.lockstep = bool(gp("lockstep").value)
        start_spec = self._start_spec()   # checked before a PyBullet world exists to leak
        warm_up(skin, self.dt)     # the first tick must not wait for numba's cache
        self.world = GripperWorld(skin=skin, dt=self.dt, gui=bool(gp("gui").value),
                                  seed=int(gp("seed").value))
        self.rng = np.random.default_rng(int(gp("seed").value))
        # One tick's samples, filled step by step and cut per digit when the tick is
        # published (sim/ticks.py: the one StepResult -> TaxelBlock conversion).
        self.samples = TickSamples(self.world, self.n)
        self.command = GripCommand()
        self.tick = 0
        self.dead_taxels = TaxelFaults()
        self.rejected_commands = 0
        self._last_answer: float | None = None
        #: the tick's stream messages, one per publisher, refilled every tick
        self._msgs = MessageCache()

        q = topics.STREAM_QOS
        self.pub_taxels = {d: self.create_publisher(TaxelArray, topics.taxels(d), q)
                           for d in DIGITS}
        self.pub_wrench = {d: self.create_publisher(WrenchStamped, topics.wrench(d), q)
                           for d in DIGITS}
        self.pub_taxel_truth = {d: self.create_publisher(TaxelGroundTruth, topics.taxel_truth(d),
                                                         q) for d in DIGITS}
        self.pub_object_truth = self.create_publisher(ObjectGroundTruth, topics.OBJECT_TRUTH, q)
        self.pub_clock = self.create_publisher(Clock, "/clock", 10)
        self.pub_percept = self.create_publisher(ObjectPercept, topics.PERCEPT, topics.LATCHED_QOS)
        self.pub_reset = self.create_publisher(Header, topics.SCENE_RESET, topics.LATCHED_QOS)
        self.create_subscription(GripCommandMsg, topics.GRIP_COMMAND, self._on_command,
                                 topics.COMMAND_QOS)
        self.create_service(ResetScene, topics.RESET_SCENE_SRV, self._on_reset_scene)

        self._reset(start_spec)
        # The node's own timers run on the steady clock: with use_sim_time the node
        # clock follows /clock, which this node itself publishes only when it ticks.
        self._steady = RosClock(clock_type=ClockType.STEADY_TIME)
        if self.lockstep:
            self.timer = self.create_timer(0.5, self._lockstep_watchdog, clock=self._steady)
        else:
            self.timer = None
            self._schedule_free_running()
            self.add_post_set_parameters_callback(self._on_params_set)
        self.add_on_set_parameters_callback(self._refuse_in_lockstep)
        EndpointReporter(self)
        self.get_logger().info(
            f"{'lockstep' if self.lockstep else 'free-running'} at {1 / self.dt:g} Hz, "
            f"{self.n} steps per tick, pads {skin.rows}x{skin.cols} at {skin.pitch_m * 1e3:g} mm")

    # -- scene -------------------------------------------------------------------
    def _start_spec(self) -> ObjectSpec:
        gp = self.get_parameter
        name = gp("object.material").value
        if name not in self.materials:
            raise UserError(f"parameter 'object.material': unknown material '{name}' "
                            f"(known: {', '.join(sorted(self.materials))})")
        size = list(gp("object.size_m").value)
        mass = gp("object.mass_kg").value
        d = {"material": name, "size_m": size, "visual_id": gp("object.visual_id").value or name,
             "surface_angle_deg": gp("object.surface_angle_deg").value}
        d.update({"mass_kg": mass} if mass > 0 else {"mass_kg": None})
        return ObjectSpec.from_dict(d, self.materials)

    def _reset(self, spec: ObjectSpec) -> None:
        state = self.world.reset(spec)
        gp = self.get_parameter
        self.dead_taxels = TaxelFaults(gp("fault.dead_taxels").value,
                                       gp("fault.dead_taxel_seed").value)
        self.tick = 0
        self.command = GripCommand()
        self._last_answer = None  # no controller engaged yet in this scene
        self.pub_reset.publish(Header(stamp=to_time(state.t), frame_id=spec.visual_id))
        self.pub_percept.publish(self._percept(spec, state, state.t))

    def _percept(self, spec: ObjectSpec, state: StepResult, stamp: float) -> ObjectPercept:
        noise = self.get_parameter("percept.size_noise_m").value
        size = np.asarray(spec.size_m) + (self.rng.normal(0.0, noise, 3) if noise > 0 else 0.0)
        size = np.maximum(size, 1e-3)
        recognized = self.get_parameter("percept.recognize_material").value
        percept = Percept(visual_id=spec.visual_id,
                          material=spec.material.name if recognized else "unknown",
                          size_m=tuple(float(s) for s in size),
                          surface_angle_rad=math.radians(spec.surface_angle_deg),
                          position_m=tuple(float(c) for c in state.object_position))
        fault = FaultSpec(percept_material=self.get_parameter("fault.percept_material").value)
        return percept_to_msg(fault.percept(percept), stamp)

    def _check_percept_material(self, value) -> str | None:
        if value in ("", "unknown") or value in self.materials:
            return None
        return (f"unknown material {echo(value)} (known: {', '.join(sorted(self.materials))}, "
                "or 'unknown', or '' for no fault)")

    def _on_reset_scene(self, req: ResetScene.Request,
                        res: ResetScene.Response) -> ResetScene.Response:
        try:
            spec = spec_from_msg(req.spec, self.materials)
            self.world.reseed(int(req.seed))
            self.rng = np.random.default_rng(int(req.seed))   # vision noise, like the world's
            self._reset(spec)
        except UserError as exc:
            self.get_logger().warning(f"reset_scene rejected: {exc}")
            res.success, res.message = False, str(exc)
            return res
        res.success = True
        res.message = f"spawned {spec.visual_id} ({spec.material.name}, {spec.mass:.3f} kg)"
        self.get_logger().info(res.message)
        return res

    # -- commands and ticks --------------------------------------------------------
    def _on_command(self, msg: GripCommandMsg) -> None:
        try:
            cmd = command_from_msg(msg)
        except UserError as exc:
            self.rejected_commands += 1
            self.get_logger().warning(f"grip command rejected: {exc}", throttle_duration_sec=1.0)
            return
        if not self.lockstep:
            self.command = cmd
            return
        if msg.tick != self.tick:
            self.get_logger().warning(
                f"lockstep: command for tick {msg.tick} ignored, waiting for tick {self.tick}",
                throttle_duration_sec=1.0)
            return
        self.command = cmd
        self._last_answer = time.monotonic()
        self.run_tick()

    def _lockstep_watchdog(self) -> None:
        if self._last_answer is None:  # waiting for a controller to start is normal
            return
        waited = time.monotonic() - self._last_answer
        if waited > self.get_parameter("lockstep_warn_s").value:
            self.get_logger().warning(
                f"lockstep: waiting {waited:.1f} s for a GripCommand with tick {self.tick}",
                throttle_duration_sec=5.0)

    def _refuse_in_lockstep(self, params) -> SetParametersResult:
        if self.lockstep and any(p.name == "real_time_factor" for p in params):
            return SetParametersResult(
                successful=False, reason="real_time_factor applies to free-running mode only; "
                "in lockstep the controller's commands set the pace")
        return SetParametersResult(successful=True)

    def _on_params_set(self, params) -> None:
        if any(p.name == "real_time_factor" for p in params):
            self._schedule_free_running()

    def _schedule_free_running(self) -> None:
        rtf = self.get_parameter("real_time_factor").value
        period = self.n * self.dt / rtf if rtf > 0 else 0.0
        if self.timer is not None:
            self.destroy_timer(self.timer)
        self.timer = self.create_timer(max(period, 1e-4), self.run_tick, clock=self._steady)

    def run_tick(self) -> None:
        """Run ``samples_per_tick`` physics steps with the current command and publish."""
        state = self.samples.run(self.command)
        self._publish(state)
        self.tick += 1

    def _publish(self, state: StepResult) -> None:
        """The tick's sensing, then its ground truth, then the clock."""
        last = state.t
        msgs = self._msgs
        wrench = state.wrench          # both digits' (a property: built on each access)
        for d, block in self.samples.taxel_blocks(self.tick).items():
            self.tracer.stamp(f"taxels/{d}", self.tick)   # as its publication starts
            self.pub_taxels[d].publish(taxels_to_msg(self.dead_taxels.apply(block),
                                                     msgs.get(("taxels", d), TaxelArray)))
            self.pub_wrench[d].publish(wrench_to_msg(wrench[d], last,
                                                     msg=msgs.get(("wrench", d), WrenchStamped)))
        # Ground truth costs about 0.1 ms a tick to build; the streams are volatile, so
        # with no reader matched nothing is lost by not building it.
        for d in DIGITS:
            if self.pub_taxel_truth[d].get_subscription_count() == 0:
                continue
            self.pub_taxel_truth[d].publish(taxel_truth_to_msg(
                self.samples.taxel_truth(self.tick, d), msgs.get(("truth", d), TaxelGroundTruth)))
        if self.pub_object_truth.get_subscription_count() > 0:
            spec = self.world.spec
            faces = spec.face_materials
            self.pub_object_truth.publish(object_truth_to_msg(ObjectTruth(
                tick=self.tick, stamp=last,
                pose=Pose(state.object_position, state.object_orientation),
                table_contact=state.object_table_contact, table_normal_n=state.table_normal_n,
                mu_static={d: faces[d].mu_static for d in DIGITS},
                mu_dynamic={d: faces[d].mu_dynamic for d in DIGITS}, mass_kg=spec.mass),
                msgs.get("object_truth", ObjectGroundTruth)))
        if self.pub_clock.get_subscription_count() > 0:   # volatile too: no reader, no loss
            self.pub_clock.publish(Clock(clock=to_time(last)))

    def destroy_node(self) -> None:
        """Disconnect PyBullet and write the tick trace (when tracing) before the node goes."""
        self.tracer.flush()
        world = getattr(self, "world", None)
        if world is not None:
            world.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run dexgrip_ros sim_node``."""
    return run_node(SimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
