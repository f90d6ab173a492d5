"""The whole hand loop in one process, without ROS: for tests, tuning and benchmarks.

Per control tick ``k`` (the node graph's order and tick semantics, lockstep):

1. the world runs ``samples_per_tick`` physics steps with the command of tick k
   (:class:`dexgrip_ros.sim.ticks.TickSamples`, the conversion sim_node publishes);
2. each digit's taxel block goes through its :class:`AfferentPopulation` (seeded
   ``seed * 2 + digit index``, as afferent_node) and its :class:`LoopSlipEstimator`
   (the committed ``models/slip-loop.pt``): the SlipEstimate share, and its onset
   (the share crossing the estimator's threshold upwards, as estimator_node flags it);
3. the friction window (:class:`dexgrip_ros.control.preload.PreloadWindow`, from the
   taxels alone) is tracked; at its end tick the optional ``friction`` hook is called
   per digit with the window's :class:`~dexgrip_ros.control.api.DigitSense` of each
   tick (ticks c+1 .. c+W, oldest first) and its mu goes into that tick's
   ``Observation.friction`` -- as estimator_node publishes FrictionEstimate;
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
from pathlib import Path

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
from dexgrip_ros.control.preload import PreloadWindow
from dexgrip_ros.control.scoring import LiftTrace, TraceBuilder
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.core.sensing import ObjectPercept, UnitTable
from dexgrip_ros.errors import UserError
from dexgrip_ros.sim.skin import SkinConfig
from dexgrip_ros.sim.ticks import TickSamples
from dexgrip_ros.sim.world import GripperWorld, StepResult

#: friction hook: (digit, the window's DigitSense per tick) -> mu
FrictionHook = Callable[[str, Sequence[DigitSense]], float]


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
    sensor_noise_n: float = 2e-4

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


class _SlipModel:
    """The loop slip model loaded once per process (it is read-only)."""

    cache: dict[str, tuple] = {}

    @classmethod
    def get(cls, path: str | None):
        from dexgrip_ros.estimation.loop import model_paths
        from dexgrip_ros.estimation.models import load_model

        key = str(path or model_paths()["trial"])
        if key not in cls.cache:
            cls.cache[key] = load_model(Path(key))
        return cls.cache[key]


@dataclass
class LoopResult:
    """A lift's outcome: the controller's report, the per-tick trace, the wall time."""

    report: LiftReport
    trace: LiftTrace
    wall_s: float
    ticks: int


def run_lift(controller: Controller, spec: ObjectSpec, goal: LiftGoal | None = None,
             prior: MemoryPrior | None = None, *, seed: int = 0,
             friction: FrictionHook | None = None, config: LoopConfig | None = None,
             skin: SkinConfig | None = None, world: GripperWorld | None = None,
             percept: ObjectPercept | None = None) -> LoopResult:
    """Lift ``spec`` with ``controller`` in the world; report and trace.

    ``world``: reuse a world (its skin and dt win; it is reseeded with ``seed``), else
    one is made with ``skin`` (default: sim_node's SkinConfig) and closed at the end.
    ``percept``: override what vision reports (default :func:`percept_of`).
    """
    from dexgrip_ros.estimation.loop import LoopSlipEstimator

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
        model, meta = _SlipModel.get(cfg.slip_model)
        pops, units, slip = {}, {}, {}
        for j, d in enumerate(DIGITS):
            pops[d] = AfferentPopulation(wcfg.rows, wcfg.cols, pitch_m=wcfg.pitch_m,
                                         dt=world.dt, seed=int(seed) * 2 + j)
            units[d] = UnitTable.from_units(pops[d].units)
            slip[d] = LoopSlipEstimator(model, meta, units[d], world.dt)
        prev_share = dict.fromkeys(DIGITS, 0.0)
        window = PreloadWindow()
        window_sense: dict[str, list[DigitSense]] = {d: [] for d in DIGITS}
        mus = spec.face_materials
        tb = TraceBuilder(mu_true=tuple(mus[d].mu_static for d in DIGITS), mass_kg=spec.mass,
                          surface_angle_rad=spec.alpha_rad, tick_s=world.dt * samples.n,
                          target_height_m=goal.target_height_m)
        mu_est = [math.nan, math.nan]
        pc = percept or percept_of(spec, state, cfg.recognize_material)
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
            blocks = samples.taxel_blocks(k)
            wrench = state.wrench
            digits: dict[str, DigitSense] = {}
            onsets = []
            for d in DIGITS:
                b = blocks[d]
                spikes = pops[d].process(b.normal_n, b.shear_x_n, b.shear_y_n, t0=b.stamp)
                share = slip[d].update(spikes, b)
                onset = share >= slip[d].threshold > prev_share[d]
                prev_share[d] = share
                onsets.append(onset)
                digits[d] = DigitSense(taxels=b, units=units[d], spikes=spikes,
                                       wrench=wrench[d], slip_share=share, slip_onset=onset)
            fr: dict[str, float] = {}
            started = window.contact_tick is not None
            ended = window.observe(k, blocks)
            if started and not window.reported or ended:
                for d in DIGITS:
                    window_sense[d].append(digits[d])
            if ended and friction is not None:
                for j, d in enumerate(DIGITS):
                    mu = float(friction(d, list(window_sense[d])))
                    if not math.isfinite(mu) or mu <= 0.0:
                        raise UserError(f"friction hook: {d} mu must be finite and > 0, "
                                        f"got {mu!r}")
                    fr[d] = mu
                    mu_est[j] = mu
                window_sense = {d: [] for d in DIGITS}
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
                   events=out.events)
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
    """A stand-in friction estimator for tuning until the in-grasp one lands: TRUTH.

    Returns the face's true mu times (1 + ``rel_error``): it reads the object spec, so
    it is a test double of the estimator (a known-error oracle), never a sensing path.
    """
    mus = {d: m.mu_static for d, m in spec.face_materials.items()}

    def hook(digit: str, window: Sequence[DigitSense]) -> float:
        return mus[digit] * (1.0 + rel_error)

    return hook


def trace_commands(trace: LiftTrace) -> np.ndarray:
    """The commands of a trace as one (T, 6) array (grip, loads, arm): for comparisons."""
    return np.column_stack([trace.grip_force_n, trace.load_force_n, trace.arm_velocity_mps])
