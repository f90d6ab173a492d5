"""sim_node: the PyBullet gripper world with taxel fingertips, as a ROS node.

Publishes, per control tick of ``samples_per_tick`` physics steps:
  ``tactile/<digit>/taxels``   TaxelArray with every step's taxel forces
  ``fingertip/<digit>/wrench`` WrenchStamped, contact wrench at the tick's end
  ``object/pose``              PoseStamped, ground truth
  ``/clock``                   rosgraph_msgs/Clock, sim time
and, latched on every scene reset, ``vision/percept`` (ObjectPercept: what the
simulated vision module sees) and ``sim/scene_reset`` (std_msgs/Header).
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
``real_time_factor`` is refused in lockstep mode. The node's timers run on the
steady clock, so ``use_sim_time:=true`` (set for a whole graph) cannot stall it
on the ``/clock`` it publishes itself.
"""

from __future__ import annotations

import math
import time

import numpy as np
from builtin_interfaces.msg import Time
from dexgrip_interfaces.msg import GripCommand as GripCommandMsg
from dexgrip_interfaces.msg import ObjectPercept, TaxelArray
from dexgrip_interfaces.srv import ResetScene
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RosClock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from dexgrip_ros import topics
from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.materials import Material, load_materials
from dexgrip_ros.core.objects import DEFAULT_MASS_KG, DEFAULT_SIZE_M, ObjectSpec
from dexgrip_ros.errors import UserError
from dexgrip_ros.msgutil import to_field, to_time
from dexgrip_ros.nodeutil import (
    EndpointReporter,
    float_param,
    int_param,
    plain_param,
    run_node,
)
from dexgrip_ros.sim.skin import SkinConfig
from dexgrip_ros.sim.world import GripperWorld, StepResult

AT_START = "applies at start only; change the scene with sim/reset_scene"


def command_from_msg(msg: GripCommandMsg) -> GripCommand:
    """Message → validated core command (raises UserError on NaN, range, ...)."""
    v = msg.arm_velocity_mps
    return GripCommand(grip_force_n=msg.grip_force_n, load_force_thumb_n=msg.load_force_thumb_n,
                       load_force_finger_n=msg.load_force_finger_n,
                       arm_velocity_mps=(v.x, v.y, v.z)).validate()


def spec_from_msg(msg, materials: dict[str, Material]) -> ObjectSpec:
    """ResetScene's ObjectSpec message → validated core spec."""
    if msg.material not in materials:
        known = ", ".join(sorted(materials))
        raise UserError(f"unknown material '{msg.material}' (known: {known})")
    material = materials[msg.material]
    if msg.mu_override != 0.0:
        # Looks like the catalogue material (same name for vision) but has another friction.
        if not (math.isfinite(msg.mu_override) and 0.0 < msg.mu_override <= 3.0):
            raise UserError(f"mu_override must be in (0, 3] (or 0 for none), got {msg.mu_override}")
        ratio = material.mu_dynamic / material.mu_static
        material = Material(material.name, msg.mu_override, msg.mu_override * ratio,
                            material.density_kg_m3, f"{material.source} (mu overridden)")
    d = {"material": material,
         "size_m": (msg.size_m.x, msg.size_m.y, msg.size_m.z),
         "surface_angle_deg": math.degrees(msg.surface_angle_rad),
         "com_offset_m": (msg.com_offset_m.x, msg.com_offset_m.y, msg.com_offset_m.z),
         "visual_id": msg.visual_id or material.name}
    if msg.mass_kg == 0.0:
        d["mass_kg"], d["density_kg_m3"] = None, material.density_kg_m3
    else:
        d["mass_kg"] = msg.mass_kg  # negative or NaN: rejected by the spec's validation
    return ObjectSpec.from_dict(d, materials)


class SimNode(Node):
    """Steps the world, publishes what the fingertips feel, applies grip commands."""

    NAME = "sim_node"

    def __init__(self, **kwargs) -> None:
        # kwargs go to rclpy's Node (context, parameter_overrides, namespace, ...).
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
        gp = self.get_parameter
        try:
            skin = SkinConfig(rows=gp("rows").value, cols=gp("cols").value,
                              pitch_m=gp("pitch_m").value, radius_m=gp("pad_radius_m").value,
                              E=gp("youngs_modulus_pa").value,
                              nu=gp("poisson_ratio").value).validate()
            self.materials = load_materials(gp("materials_file").value or None)
        except (UserError, ValueError) as exc:
            raise UserError(str(exc)) from None
        self.dt = 1.0 / gp("step_hz").value
        self.n = int(gp("samples_per_tick").value)
        self.lockstep = bool(gp("lockstep").value)
        self.world = GripperWorld(skin=skin, dt=self.dt, gui=bool(gp("gui").value),
                                  seed=int(gp("seed").value))
        self.rng = np.random.default_rng(int(gp("seed").value))
        shape = (self.n, skin.rows, skin.cols)
        kinds = {"normal_n": np.float32, "shear_x_n": np.float32, "shear_y_n": np.float32,
                 "contact": np.uint8, "slipping": np.uint8}
        self._buf = {d: {k: np.zeros(shape, dtype) for k, dtype in kinds.items()}
                     for d in DIGITS}
        self.command = GripCommand()
        self.tick = 0
        self.rejected_commands = 0
        self._last_answer: float | None = None

        q = topics.STREAM_QOS
        self.pub_taxels = {d: self.create_publisher(TaxelArray, topics.taxels(d), q)
                           for d in DIGITS}
        self.pub_wrench = {d: self.create_publisher(WrenchStamped, topics.wrench(d), q)
                           for d in DIGITS}
        self.pub_pose = self.create_publisher(PoseStamped, topics.OBJECT_POSE, q)
        self.pub_clock = self.create_publisher(Clock, "/clock", 10)
        self.pub_percept = self.create_publisher(ObjectPercept, topics.PERCEPT, topics.LATCHED_QOS)
        self.pub_reset = self.create_publisher(Header, topics.SCENE_RESET, topics.LATCHED_QOS)
        self.create_subscription(GripCommandMsg, topics.GRIP_COMMAND, self._on_command,
                                 topics.COMMAND_QOS)
        self.create_service(ResetScene, topics.RESET_SCENE_SRV, self._on_reset_scene)

        self._reset(self._start_spec())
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
        self.tick = 0
        self.command = GripCommand()
        self._last_answer = None  # no controller engaged yet in this scene
        stamp = to_time(state.t)
        self.pub_reset.publish(Header(stamp=stamp, frame_id=spec.visual_id))
        self.pub_percept.publish(self._percept(spec, state, stamp))

    def _percept(self, spec: ObjectSpec, state: StepResult, stamp: Time) -> ObjectPercept:
        noise = self.get_parameter("percept.size_noise_m").value
        size = np.asarray(spec.size_m) + (self.rng.normal(0.0, noise, 3) if noise > 0 else 0.0)
        size = np.maximum(size, 1e-3)
        msg = ObjectPercept(visual_id=spec.visual_id,
                            material=(spec.material.name
                                      if self.get_parameter("percept.recognize_material").value
                                      else "unknown"),
                            surface_angle_rad=math.radians(spec.surface_angle_deg))
        msg.header.stamp = stamp
        msg.header.frame_id = "world"
        msg.size_m.x, msg.size_m.y, msg.size_m.z = (float(s) for s in size)
        msg.position_m.x, msg.position_m.y, msg.position_m.z = (
            float(c) for c in state.object_position)
        return msg

    def _on_reset_scene(self, req: ResetScene.Request,
                        res: ResetScene.Response) -> ResetScene.Response:
        try:
            spec = spec_from_msg(req.spec, self.materials)
            self.world.reseed(int(req.seed))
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
        t0 = self.world.t + self.dt
        state = None
        for i in range(self.n):
            state = self.world.step(self.command)
            for d in DIGITS:
                frame, buf = state.taxels[d], self._buf[d]
                buf["normal_n"][i] = frame.normal_n
                buf["shear_x_n"][i] = frame.shear_x_n
                buf["shear_y_n"][i] = frame.shear_y_n
                buf["contact"][i] = frame.contact
                buf["slipping"][i] = frame.slipping
        self._publish(state, to_time(t0), to_time(state.t))
        self.tick += 1

    def _publish(self, state: StepResult, first: Time, last: Time) -> None:
        cfg = self.world.skin_cfg
        for d in DIGITS:
            buf = self._buf[d]
            msg = TaxelArray(digit=d, tick=self.tick, rows=cfg.rows, cols=cfg.cols,
                             pitch_m=cfg.pitch_m, sample_period_s=self.dt, num_samples=self.n)
            msg.header.stamp, msg.header.frame_id = first, f"{d}_pad"
            msg.normal_n = to_field(buf["normal_n"], np.float32)
            msg.shear_x_n = to_field(buf["shear_x_n"], np.float32)
            msg.shear_y_n = to_field(buf["shear_y_n"], np.float32)
            msg.contact = to_field(buf["contact"], np.uint8)
            msg.slipping = to_field(buf["slipping"], np.uint8)
            self.pub_taxels[d].publish(msg)
            w = state.wrench[d]
            wmsg = WrenchStamped()
            wmsg.header.stamp, wmsg.header.frame_id = last, "world"
            f, tq = wmsg.wrench.force, wmsg.wrench.torque
            f.x, f.y, f.z = (float(x) for x in w.force)
            tq.x, tq.y, tq.z = (float(x) for x in w.torque)
            self.pub_wrench[d].publish(wmsg)
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = last, "world"
        p, o = pose.pose.position, pose.pose.orientation
        p.x, p.y, p.z = (float(x) for x in state.object_position)
        o.x, o.y, o.z, o.w = (float(x) for x in state.object_orientation)
        self.pub_pose.publish(pose)
        self.pub_clock.publish(Clock(clock=last))

    def destroy_node(self) -> None:
        """Disconnect PyBullet before the node goes."""
        world = getattr(self, "world", None)
        if world is not None:
            world.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run dexgrip_ros sim_node``."""
    return run_node(SimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
