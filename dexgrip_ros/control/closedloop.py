"""The whole hand loop in one process, without ROS: for tests, tuning and benchmarks.

Per control tick ``k`` (the node graph's order and tick semantics, lockstep):

1. the world runs ``samples_per_tick`` physics steps with the command of tick k
   (:class:`dexgrip_ros.sim.ticks.TickSamples`, the conversion sim_node publishes);
2. each digit's taxel block goes through its :class:`AfferentPopulation` (seeded
   ``seed * 2 + digit index``, as afferent_node), then taxels and spikes into
   :class:`~dexgrip_ros.estimation.online.OnlineEstimators`, estimator_node's own core:
   the slip share and onset of every digit and tick, and at the preload window's end
   (timed from the taxels) the friction estimate per digit, which goes into that
   tick's ``Observation.friction`` -- as estimator_node publishes FrictionEstimate;
4. the controller steps on the :class:`Observation` of tick k (taxels, units, spikes,
   fingertip wrench, slip estimate, friction) and answers the command of tick k+1.

The controller sees nothing else: the world's truth (slipping flags, table contact,
pose, mu) goes only into the :class:`~dexgrip_ros.control.scoring.LiftTrace`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dexgrip_ros.afferents.model import AfferentPopulation
from dexgrip_ros.control.api import (
    ABORTED,
    Controller,
    DigitSense,
    LiftGoal,
    LiftReport,
    MemoryPrior,
    Observation,
)
from dexgrip_ros.control.scoring import LiftTrace, TraceBuilder
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.core.sensing import ObjectPercept, UnitTable, repair_dead_taxels
from dexgrip_ros.errors import UserError
from dexgrip_ros.faults import FaultSpec, TaxelFaults, spike_channels
from dexgrip_ros.sim.skin import SENSOR_NOISE_N, SkinConfig
from dexgrip_ros.sim.ticks import TickSamples
from dexgrip_ros.sim.world import GripperWorld, StepResult

#: friction hook: (digit, the window's spike blocks per tick, oldest first) -> mu
FrictionHook = Callable[[str, Sequence[Any]], float]


@dataclass(frozen=True)
class LoopConfig:
    """The loop's settings: the node graph's defaults (sim_node, afferent_node)."""

    #: physics steps per control tick (sim_node ``samples_per_tick``)
    samples_per_tick: int = 10
    #: physics step (s): sim_node's 1 kHz
    dt: float = 1e-3
    #: hard stop of a lift (s of sim time): a controller that never ends is aborted
    max_duration_s: float = 15.0
    #: slip model (None: the committed models/slip-loop.pt)
    slip_model: str | None = None
    #: vision names the material (sim_node ``percept.recognize_material``)
    recognize_material: bool = True
    #: taxel sensor noise (N) when no skin is given: the 0.2 mN tactile sensor the
    #: loop slip model was trained with (estimation/loopdata.py ``sensor_noise_n``).
    #: sim_node's SkinConfig default is a 10 nN numerical floor, on which the model
    #: reads a share of 0.13-0.2 in a quiet hold (above its 0.10 threshold).
    sensor_noise_n: float = SENSOR_NOISE_N

    @property
    def tick_s(self) -> float:
        return self.samples_per_tick * self.dt


def percept_of(spec: ObjectSpec, state: StepResult, recognize_material: bool = True
               ) -> ObjectPercept:
    """What the simulated vision reports (sim_node's percept without size noise)."""
    return ObjectPercept(visual_id=spec.visual_id or spec.material.name,
                         material=spec.material.name if recognize_material else "unknown",
                         size_m=tuple(float(s) for s in spec.size_m),
                         surface_angle_rad=math.radians(spec.surface_angle_deg),
                         position_m=tuple(float(c) for c in state.object_position))


@dataclass
class LoopResult:
    """A lift's outcome: the controller's report, the per-tick trace, the wall time."""

    report: LiftReport
    trace: LiftTrace
    wall_s: float
    ticks: int


def run_lift(controller: Controller, spec: ObjectSpec, goal: LiftGoal | None = None,
             prior: MemoryPrior | None = None, *, seed: int = 0,
             friction: FrictionHook | bool = True, config: LoopConfig | None = None,
             skin: SkinConfig | None = None, world: GripperWorld | None = None,
             percept: ObjectPercept | None = None, faults: FaultSpec | None = None
             ) -> LoopResult:
    """Lift ``spec`` with ``controller`` in the world; report and trace.

    ``world``: reuse a world (its skin and dt win; it is reseeded with ``seed``), else
    one is made with ``skin`` (default: sim_node's SkinConfig) and closed at the end.
    ``percept``: override what vision reports (default :func:`percept_of`).
    ``friction``: True: the committed in-grasp estimator (as estimator_node); False:
    no friction estimate (the controller falls back on memory or its prior); a
    :data:`FrictionHook` in the network's place.
    ``faults``: a :class:`~dexgrip_ros.faults.FaultSpec` applied where the graph applies
    it (dead taxels on the sensor's blocks, the afferents' silenced classes, noise and
    latency, vision's material); its stale memory and controller constants are the
    caller's (``prior``, the controller's params: ``control/faultstudy.py``).
    """
    from dexgrip_ros.core.estimates import FrictionEstimate

    cfg = config or LoopConfig()
    goal = (goal or LiftGoal()).validate()
    prior = prior or MemoryPrior()
    spec = spec.validate()
    own = world is None
    if own:
        world = GripperWorld(skin=skin or SkinConfig(noise_n=cfg.sensor_noise_n), dt=cfg.dt,
                             seed=seed)
    else:
        world.reseed(seed)
    try:
        state = world.reset(spec)
        samples = TickSamples(world, cfg.samples_per_tick)
        wcfg = world.skin_cfg
        fault = faults or FaultSpec()
        dead = TaxelFaults(fault.dead_taxels, fault.dead_taxel_seed)
        channels = spike_channels(fault, wcfg.noise_n, int(seed))
        pops, units = {}, {}
        for j, d in enumerate(DIGITS):
            pops[d] = AfferentPopulation(wcfg.rows, wcfg.cols, pitch_m=wcfg.pitch_m,
                                         dt=world.dt, seed=int(seed) * 2 + j)
            units[d] = UnitTable.from_units(pops[d].units)
        estimators = _estimators(cfg.slip_model, friction)
        estimators.reset()
        mus = spec.face_materials
        tb = TraceBuilder(mu_true=tuple(mus[d].mu_static for d in DIGITS), mass_kg=spec.mass,
                          surface_angle_rad=spec.alpha_rad, tick_s=world.dt * samples.n,
                          target_height_m=goal.target_height_m,
                          com_lever_m=abs(spec.com_offset_m[0]))
        mu_est = [math.nan, math.nan]
        pc = fault.percept(percept or percept_of(spec, state, cfg.recognize_material))
        cmd = controller.start(goal, pc, prior)
        max_ticks = int(round(cfg.max_duration_s / (world.dt * samples.n)))
        wall0 = time.perf_counter()
        k = 0
        phase = "init"
        while not controller.done:
            if k >= max_ticks:
                controller.abort(f"closed loop: no end after {cfg.max_duration_s:g} s")
                break
            ran = cmd
            state = samples.run(ran)
            # the sensor's dead taxels (a fault), then the readers' repair of them
            blocks = {d: repair_dead_taxels(b)
                      for d, b in dead.apply_all(samples.taxel_blocks(k)).items()}
            wrench = state.wrench
            spikes, out = {}, []
            for d in DIGITS:
                b = blocks[d]
                spikes[d] = channels[d].encode(pops[d], b.normal_n, b.shear_x_n, b.shear_y_n,
                                               t0=b.stamp)
                out += estimators.add_taxels(b)
            for d in DIGITS:
                out += estimators.add_spikes(d, units[d], spikes[d])
            slip = {e.digit: e for e in out if not isinstance(e, FrictionEstimate)}
            fr = {e.digit: e.mu for e in out if isinstance(e, FrictionEstimate)}
            if set(slip) != set(DIGITS) or any(e.tick != k for e in slip.values()):
                raise UserError(f"closed loop: tick {k} without a slip estimate per digit")
            for j, d in enumerate(DIGITS):
                if d in fr:
                    mu_est[j] = fr[d]
            digits = {d: DigitSense(taxels=blocks[d], units=units[d], spikes=spikes[d],
                                    wrench=wrench[d], slip_share=slip[d].share,
                                    slip_onset=slip[d].onset) for d in DIGITS}
            onsets = [slip[d].onset for d in DIGITS]
            obs = Observation(tick=k, t=float(state.t), digits=digits, friction=fr)
            out = controller.step(obs)
            phase = out.phase
            tang = state.contact_tangential_n
            tb.add(t=float(state.t), phase=phase, grip_force_n=ran.grip_force_n,
                   load_force_n=(ran.load_force_thumb_n, ran.load_force_finger_n),
                   arm_velocity_mps=tuple(ran.arm_velocity_mps),
                   slip_share=tuple(digits[d].slip_share for d in DIGITS),
                   slip_onset=tuple(onsets), object_z_m=float(state.object_position[2]),
                   table_contact=state.object_table_contact,
                   true_slip_share=tuple(state.slip_fraction[d] for d in DIGITS),
                   contact_normal_n=tuple(state.contact_normal_n[d] for d in DIGITS),
                   contact_tangential_n=tuple(tuple(tang[d]) for d in DIGITS),
                   events=out.events, object_orientation=state.object_orientation)
            cmd = out.command
            k += 1
        wall = time.perf_counter() - wall0
        report = controller.report()
        tb.mu_estimate = tuple(mu_est)
        rep = {"outcome": report.outcome, "reason": report.reason,
               "slip_events": report.slip_events, "time_to_liftoff_s": report.time_to_liftoff_s,
               "estimated_weight_n": report.estimated_weight_n,
               "aborted": report.outcome == ABORTED}
        return LoopResult(report=report, trace=tb.build(rep), wall_s=wall, ticks=k)
    finally:
        if own:
            world.close()


def stand_in_friction(spec: ObjectSpec, rel_error: float = 0.0) -> FrictionHook:
    """A stand-in friction estimate for tuning: TRUTH, with a chosen relative error.

    Returns the face's true mu times (1 + ``rel_error``): it reads the object spec, so
    it is a test double of the estimator (a known-error oracle for sensitivity
    studies), never a sensing path; the default loop uses the in-grasp network.
    """
    mus = {d: m.mu_static for d, m in spec.face_materials.items()}

    def hook(digit: str, window: Sequence[Any]) -> float:
        return mus[digit] * (1.0 + rel_error)

    return hook


_MODELS: dict[tuple, Any] = {}


def _estimators(slip_model: str | None, friction: FrictionHook | bool):
    """The online estimators for a lift (models loaded once per process, then reset)."""
    from dexgrip_ros.estimation.online import OnlineEstimators

    if callable(friction):
        return OnlineEstimators(slip_model, friction)
    key = (slip_model, bool(friction))
    if key not in _MODELS:
        _MODELS[key] = OnlineEstimators(slip_model, None if friction else False)
    return _MODELS[key]


def trace_commands(trace: LiftTrace) -> np.ndarray:
    """The commands of a trace as one (T, 6) array (grip, loads, arm): for comparisons."""
    return np.column_stack([trace.grip_force_n, trace.load_force_n, trace.arm_velocity_mps])
