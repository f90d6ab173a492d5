"""The phase controller: the thesis's force control module (ch. 4, Algorithms 1-8).

A state machine over the phases of a human lift (thesis §2.4, §4.10), driven only by
what a real hand senses (taxel forces, afferent spikes, fingertip wrenches, the slip
and friction estimates, the percept and memory). Phases (``TickOutput.phase``):

``approach`` / ``preload``
    Algorithm 3 through :class:`~dexgrip_ros.control.preload.Preload` (close at 0.5 N
    until both digits touch, ramp to 6 N, settle). At the window's end the friction
    estimate (``Observation.friction``, per digit) is fused with memory:
    rho_d = k * (1/mu_ANN) + (1 - k) * rho_memory (slip ratios GF/LF_d at slip). No
    estimate: memory alone; neither: ``1 / prior_mu`` (a conservative mu, corrected
    by the slip loop). Memory that disagrees with the estimate by more than
    ``memory_disagree_factor`` is not fused (a look-alike of another friction, or a
    record ratcheted by earlier lifts). Shape adaptation (§4.4) turns the flat-face slip
    ratio into the ratio for the percept's surface angle; the safety margin multiplies
    it. With an estimate, no correction ever raises a digit's flat ratio beyond
    ``ratio_cap_factor`` x 1/mu_ANN, nor its shaped ratio beyond that factor x the
    estimate's shaped ratio (the ratchet bound). On a face narrowing upward the margin is
    also one on the friction (``taper_friction_margin``: near the friction cone a grip
    margin is a few per cent of mu), and pads a probe found sliding whole there keep at
    least (1 + margin) x the shaped ratio of the sliding friction their wrenches read
    (``slide_measure_share``: the kinetic ratio that stops them).
``loading``
    Algorithm 4: the load rises on both digits (equal shares by default,
    ``load_share_by_friction``) and the grip follows
    it at the ratio (GF = max_d rho_d LF_d, never below ``grip_floor_n``; the 6 N of
    the preload relaxes onto this law); the load's rate is bell-shaped, peaking at
    half of ``k_mec`` x the expected weight (minimum-jerk ease); past it, bursts of
    ``burst_gain`` probe for the lift-off (Algorithm 1's heavier-than-expected mode).
    Test Lift-off combines cues: the measured load (the vertical force of the
    fingertip wrenches) no longer follows the commanded load (the object moves with
    the digits: the excess goes into the actuators' damping), confirmed over
    ``liftoff_ticks``; an FA-II burst on both digits shortens the confirmation. A
    slip at the same time vetoes it (a digit sliding on the object also loses load).
    The grip probe tells them apart: with the load held and the grip raised, a lifted
    object's measured load stays at its weight; a sliding digit's follows the grip
    (``probe_follow``), and on a face narrowing upward the pads squeezed up it make it
    fall (``probe_drop_gain``): both are slips, and the deficit they explain does not
    start the next probe.
``transitional``
    Algorithm 6: the arm rises at ``lift_speed_mps`` (raised-cosine start and stop)
    to the goal's height; the grip is raised by ``k_stop`` while the arm decelerates,
    then restored.
``hold``
    Algorithm 7: the goal's horizontal translation (arm x/y velocity, raised cosine),
    then the rest of the hold static; the load servos onto the measured load; the
    weight is measured from the load in the static part. In the steady hold the margin
    decays from ``safety_margin`` toward ``hold_margin_min`` (``hold_margin_decay_s``)
    until the skin reads the share of ``hold_band_margin`` (the search ends a step above):
    the grip settles toward the slip ratio, as people's does.
    From the rise (transitional) on, an in-grasp roll (:mod:`dexgrip_ros.control.slide`:
    the two contacts moving apart on the pads, read from the fingertip wrenches' moment)
    is a slide: the margin is restored and the digits' loads part by ``slide_gain`` x
    grip x the sensed roll, a couple that turns the object back; a slide past
    ``slide_report_m`` is named in the result's reason and the lift is not remembered.
``replace``
    Algorithm 8: the arm goes down at ``replace_speed_mps`` until the table is
    sensed: the measured load drops by ``table_drop`` of the held weight (or by half
    that with an FA-II burst on both digits); then the load falls to ``k_table`` of
    itself, the arm stops, ``settle_s`` passes.
``unloading`` / ``release``
    The load to 0, then the grip to 0; done when neither digit touches.
giving up (no lift-off within the loading bounds)
    Shown as ``replace``: the grip is kept, the arm comes back to where it started, the
    load eases to 0 over ``giveup_lower_s`` (the digits and an object they carry sink
    onto the table), the arm goes lower (at most ``giveup_descent_m``) if the digits
    still carry it, and only when the measured load is gone (the table carries the
    object) does the hand open (``release``); outcome ``not_lifted``.

Test Slip / Slip Correction (per digit, from the rise on; in loading the grip probe
decides). A hold at a margin m slides a Cattaneo-Mindlin annulus of
1 - (m/(1+m))^(2/3) of each pad (0.80 at m 0.1, 0.57 at 0.4): a share the controller's own
margin explains is no slip. Each tick the controller expects the share
:func:`mindlin_share` (u) of its utilisation u = the slip ratio it uses for the digit x
the digit's tangential over grip-axis force (its fingertip wrench), and a slip is the
SlipEstimate share above it by at least ``slip_threshold`` (steady hold) or
``slip_threshold_moving`` of the stick zone the margin leaves, (share - expected) /
(1 - expected), for ``slip_confirm_ticks`` ticks, or ``slip_strong_share`` of it at once;
while the controller's own grip falls faster than ``slip_fall_rate_nps`` the expected
share is at least ``slip_fall_share`` (a falling grip un-flattens the pad and slides its
edge: an efference copy, as the gate of a fast-changing grip). Once the object was sensed
rolling in the grasp (a slide, below) no share is explained: the expected share is 0.
The correction raises that digit's ratio by the friction the controller over-estimated,
u(share) / u(expected) with u(s) = 1 - (1 - s)^(3/2) (:func:`mindlin_utilisation`),
between x (1 + slip_step_min) and x (1 + slip_gain); the digit is then refractory for
``slip_refractory_s``. Once lifted the increase is transient: it decays to the digit's
base ratio in ``hold_relax_s``, and only ``slip_step_min`` stays. The steady hold's
margin search (the margin decaying toward ``hold_margin_min``) ends when the estimate
reaches the share of ``hold_band_margin`` (0.80 at 0.1, the human band's lower edge): the
margin steps up by ``hold_margin_step`` and stays (no ratio change). Memory is told the
ratio without the loading probes' increments (``_Digit.ratio_mem``). In loading the load
also pauses for that time (thesis §4.9: grip rate up, load rate down).

Torque loads (§4.3, :mod:`dexgrip_ros.control.torsion`): from the lift-off on, each
digit's torsion about its contact normal, read from its fingertip wrench, needs the grip
of thesis eq. 4.2 (Lubkin's full-slip moment 0.59 mu P a, a the pad's Hertz contact
radius) with ``torsion_margin``, at the digit's friction as it was at the lift-off;
torsion and linear load together on an ellipse. The torsion's part of the grip rises
at ``torsion_rate_up_nps`` and the rise waits while it lags (the object's torque comes
as it leaves its support). A contact already turning reads its sliding moment, which
with the margin still asks for more grip: the grip climbs until the turning stops.
A late or incomplete spike stream (:mod:`dexgrip_ros.control.afferent_check`, judged at the
preload's end from the grasp's own contact: the spikes' lag behind the taxels, a type I
class silent) makes both estimates wrong numbers: the controller then uses neither (no
friction estimate: memory, else ``impaired_prior_mu``; no slip share once lifted, so no
slip correction and no margin search) and keeps the law's full ``safety_margin``;
``report().metrics['sensing_faults']`` says what it found.
Fail-safe: :meth:`abort` keeps the grip (never opens). Outcomes in :mod:`dexgrip_ros.control.api`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from dexgrip_ros.control.afferent_check import AfferentCheck, AfferentCheckParams
from dexgrip_ros.control.api import (
    ABORTED,
    DROPPED,
    NOT_LIFTED,
    REJECTED,
    RELEASED,
    LiftGoal,
    LiftReport,
    MemoryPrior,
    Observation,
    TickOutput,
)
from dexgrip_ros.control.preload import FAILED, Preload, PreloadParams, contact_force
from dexgrip_ros.control.slide import PAD_RADIUS_M, SlideDetector, SlideParams
from dexgrip_ros.control.torsion import (
    PAD_ALPHA_M3_PER_N,
    combined_grip_n,
    contact_torsion_nm,
    torsion_grip_n,
)
from dexgrip_ros.core.command import MAX_FORCE_N, GripCommand
from dexgrip_ros.core.constants import DIGITS, GRAVITY_MPS2
from dexgrip_ros.core.sensing import FA_II, ObjectPercept
from dexgrip_ros.errors import UserError

INIT, APPROACH, PRELOAD, LOADING, TRANSITIONAL, HOLD, REPLACE, UNLOADING, RELEASE, DONE = (
    "init", "approach", "preload", "loading", "transitional", "hold", "replace", "unloading",
    "release", "done")
PHASES = (INIT, APPROACH, PRELOAD, LOADING, TRANSITIONAL, HOLD, REPLACE, UNLOADING, RELEASE,
          DONE)


@dataclass(frozen=True)
class PhaseParams:
    """Every constant of the phase controller, with its source.

    Forces N, times s, speeds m/s; "design" marks a value of this controller chosen
    (and tuned, docs/CONTROL.md) here, not taken from the thesis or a measurement.
    """

    # -- initialization (Algorithm 2)
    #: density assumed for an unknown material (kg/m^3): thesis Alg. 2 "LowDensityValue";
    #: 300 is below every catalogue material (config/materials.yaml: 450-2700), so the
    #: weight is underestimated and the lift-off found by probing, never overshot
    low_density_kg_m3: float = 300.0
    # -- preload / friction (Algorithm 3)
    #: weight of the network's estimate against memory: thesis Alg. 3's 0 < k < 1
    #: (no value given); design: equal trust
    k_ann: float = 0.5
    #: mu assumed with neither an estimate nor memory: design, a conservative value
    #: (most catalogue materials are above it; slippery ones are caught by slip correction)
    prior_mu: float = 0.4
    #: safety margin on the slip ratio: thesis §4.10 (20 % "with a good sensor system";
    #: humans 10-30 %, Johansson & Westling 1984)
    safety_margin: float = 0.2
    #: largest slip ratio the controller ever uses (GF/LF per digit): design; mu 0.05
    max_ratio: float = 20.0
    #: with an in-grasp friction estimate, no correction (slip or probe) raises a digit's
    #: flat slip ratio beyond this x the estimate's 1/mu: the estimate measures this
    #: object's face at the preload (the committed model errs low: within -35 %..+5 % of
    #: the true mu over the standard suite, docs/CONTROL.md), so a ratio ratcheted past
    #: it by the estimator's false alarms or the probes' wedge reading is not physics
    #: (measured: ratchets to 4-8x the estimate's ratio on look-alikes and tapers)
    ratio_cap_factor: float = 1.5
    #: memory that disagrees with the estimate by more than this factor (either way) is
    #: not fused: a look-alike of another friction (same visual id) or a ratcheted record;
    #: the estimate of this very object wins (design)
    memory_disagree_factor: float = 1.5
    #: on a face narrowing upward the shaped-ratio cap (ratio_cap_factor x the
    #: estimate's shaped ratio) is also at least the shaped ratio of a face this share
    #: slipperier than the estimate: near the friction cone (tan alpha close to mu) the
    #: shaped ratio grows steeply with 1/mu, so 1.5 x it is a mu error of a few per cent
    #: (silk at +15 deg: mu 0.352 for the estimate 0.382, the true mu 0.35), less than
    #: the estimate's own error (docs/CONTROL.md: -35..+9 % intact, +14..+23 % with
    #: doubled afferent noise). Design; flat and widening faces are unaffected
    taper_cap_mu_error: float = 0.2
    #: on a face narrowing upward the grip law's ratio is at least the shaped ratio of a
    #: face this share slipperier than the slip ratio in use, shape_ratio((1 + m) SR):
    #: a margin on the friction (the normal force), not only on the grip. People keep
    #: their safety margin in the normal force nearly constant across surface angles
    #: (Jenmalm 1998, thesis §2.12.1); the grip margin ``safety_margin`` is, near the
    #: friction cone (tan alpha close to mu), a margin of a few per cent in friction
    #: (silk at +15 deg: 20 % of grip is 4 % of mu), less than the estimate's error and
    #: the gap to the sliding friction (catalogue mu_d/mu_s 0.80-0.89). There a contact
    #: that breaks loose slides at mu_d, which needs the shaped ratio of mu_d to stop
    #: (silk at +15 deg: 34 against 13 at mu_s), beyond the actuators' force for any
    #: but the lightest loads. 0.10: the lower end of people's margins (10-40 %,
    #: Johansson & Westling 1984), kept through the hold (a floor on the law's ratio:
    #: the hold's margin search lowers the grip margin, never this ratio). Measured
    #: (docs/CONTROL.md): the +15 deg silk taper at 4 % in friction broke loose at
    #: 0.4 s and was not lifted; at 9 % it crept 0.2 mm/s and was lifted. Flat and
    #: widening faces are unaffected. 0: no floor
    taper_friction_margin: float = 0.10
    #: an in-grasp estimate below this mu is taken as this mu: the committed network was
    #: trained on faces of mu 0.10-1.30 (docs/ESTIMATION.md, the grasp protocol's grid),
    #: so an output below 0.10 is an extrapolation of a regression, not a measurement
    #: (measured: with 10 % dead taxels and doubled afferent noise the finger of a
    #: mu 0.2 block read 0.068, the grip law asked 45 N for a 0.5 kg block and the
    #: object twisted out of the grasp at lift-off; docs/CONTROL.md)
    mu_estimate_min: float = 0.10
    # -- loading (Algorithm 4)
    #: load shared between the digits by their faces' friction (1: LF_d proportional to
    #: mu_d, thesis Alg. 4's per-digit ratios; 0: equal halves). With equal halves the
    #: grip is set by the slipperier face and the margin over L/(mu1+mu2) grows by
    #: (mu1+mu2)/(2 min mu) (measured: 1.8-4.5 on the suite's two-face objects). But
    #: in this hand unequal vertical forces on the two opposite faces are a torque about
    #: the axis normal to the grip plane that nothing balances (point contacts): at 1.0
    #: the standard suite had 8 drops in 43 (objects rotated out of the grasp), at 0
    #: none (measured 2026-12-21, docs/CONTROL.md). Hence 0.
    load_share_by_friction: float = 0.0
    #: share of the expected weight the smooth load ramp aims at: thesis k_mec < 1
    #: ("to avoid a force overshoot"); design value
    k_mec: float = 0.9
    #: duration of the smooth load ramp (s): design, of the order of human load phases
    #: (0.1-0.4 s, Johansson & Westling 1984) and the scripted lift's 0.4 s
    load_time_s: float = 0.30
    #: a probing burst raises the load target by this share of the current load:
    #: design (Johansson 1996b: "slow, discontinuous increases")
    burst_gain: float = 0.25
    #: smallest burst (N, total load)
    burst_min_n: float = 0.15
    #: burst period and rise time (s): design
    burst_period_s: float = 0.08
    burst_rise_s: float = 0.03
    #: grip never below this during a grasp (N): design, keeps the pads in contact
    grip_floor_n: float = 0.3
    #: fastest grip increase and decrease (N/s): a grip changing faster makes the
    #: curved pad slip radially on its own (measured: grip ramps 1 -> 5 N at mu 0.3
    #: slip 24 % of the contact at 10 N/s, none at 5 N/s; docs/CONTROL.md)
    grip_rate_up_nps: float = 5.0
    grip_rate_down_nps: float = 20.0
    #: ... once lifted (transitional, hold, replace): a slow decrease, below the slip
    #: gate, so the slip test keeps watching while the grip settles (design)
    grip_rate_down_lifted_nps: float = 1.0
    #: the slip test ignores both digits while the grip changed faster than this over
    #: the last ``gate_ticks`` (an efference copy: a harder press makes the curved pad
    #: slip radially, the flattening of docs/SIM.md, and the slip estimator reads it
    #: as slip; measured docs/CONTROL.md): design, above the hold's servo changes
    gate_rate_nps: float = 1.5
    gate_ticks: int = 4
    #: the slip test starts this long after the preload (s): the 6 N press's radial
    #: slip fades from the estimator's 20 ms window (design)
    preload_quiet_s: float = 0.05
    #: time the preload's 6 N takes to relax onto the grip law (s): design
    preload_relax_s: float = 0.10
    #: largest total load before giving up (N): two actuators' MAX_FORCE_N
    max_load_n: float = 2 * MAX_FORCE_N * 0.9
    # -- Test Lift-off (Algorithm 5, combined cues)
    #: load deficit (commanded minus measured vertical force, both digits) that says
    #: the object moves with the digits: absolute part (N) and share of the load;
    #: design, above the loading's lag (docs/CONTROL.md)
    liftoff_deficit_n: float = 0.06
    liftoff_deficit_share: float = 0.04
    #: the grip probe of a deficit: grip raised by this share, for this many ticks;
    #: lift-off when the measured load rose by less than probe_follow x the grip's
    #: relative rise (a sliding digit's load follows its grip 1:1); design
    probe_gain: float = 0.3
    probe_ticks: int = 4
    probe_follow: float = 0.3
    #: ... and only if the measured load did not fall, relative to itself, by more than
    #: probe_drop_gain x the grip's relative rise: a lifted object in the digits is in
    #: static equilibrium, so the vertical forces of the two wrenches sum to its weight
    #: whatever the grip (the pads' compliance lets it dip a little as they flatten); a
    #: load that falls faster than the grip rises while the command is held means the
    #: pads move along the faces (on a face narrowing upward a harder grip squeezes them
    #: up it, the wedge): a slip. Measured over the standard suite (docs/CONTROL.md):
    #: true lift-offs dl/dg -0.5..0 (taper -20 deg, the mu 0.2 blocks the lowest); the
    #: +15 deg silk taper's false lift-offs -10.5 and -3.8, a +20 deg taper's under
    #: doubled noise -3.1. Design value between
    probe_drop_gain: float = 1.0
    #: the grip's relative rise the band assumes at least (a grip at the actuators'
    #: limit cannot rise): design
    probe_dg_floor: float = 0.01
    #: a probe that found the pads sliding on a face narrowing upward also measures their
    #: sliding friction (mu_slide = tangential / normal force of each fingertip wrench in
    #: the face's frame, the percept's surface angle; median over the probe's ticks) when
    #: the slip estimate read at least this share over the probe (median; 0.80 is the
    #: share of a 10 % margin, hold_band_margin: a contact beyond it slides whole, not a
    #: held annulus). The digit's law ratio is then never below (1 + margin) x the
    #: shaped ratio of mu_slide (at most MAX_FORCE_N over the digit's load): a contact
    #: that broke loose slides at the kinetic friction and stops only above that ratio
    #: (at it, measured, it creeps on at 0.2 mm/s); once stopped the static friction
    #: returns above it. Silk at +15 deg: 34 (mu_d 0.30, the wrenches read 0.300)
    #: against 13 at mu_s, where the grip law's cap (1.2 x max_ratio) was 24 and the
    #: pads slid 30 mm up the faces to the end of the digits' travel (docs/CONTROL.md).
    #: Design; above 1: never
    slide_measure_share: float = 0.80
    #: ticks of deficit that start a probe
    liftoff_ticks: int = 1
    #: a deficit also exceeds this many ticks of the command's rise (the measured load
    #: lags the command by about a tick: actuator damping and pad compliance); design
    liftoff_lag_ticks: float = 2.5
    #: FA-II spikes per digit in a tick that make a burst: docs/AFFERENTS.md (2-11 at
    #: lift-off per digit within 20 ms)
    fa2_burst_spikes: int = 3
    #: an FA-II burst is a tick with at least fa2_burst_spikes above the digit's
    #: running baseline plus fa2_burst_sd standard deviations of it (a 0.2 mN
    #: sensor's noise alone makes FA-II fire ~5 spikes a tick, docs/AFFERENTS.md)
    fa2_burst_sd: float = 3.0
    #: time constant of the FA-II baseline (ticks)
    fa2_baseline_ticks: int = 20
    # -- transitional (Algorithm 6)
    #: arm speed up and down (m/s): the scripted lift's 0.1 m/s
    lift_speed_mps: float = 0.10
    #: raised-cosine ramp of the arm's starts and stops (s): design, longer than the
    #: scripted lift's 60 ms (peak acceleration pi/2 v/ramp = 1.6 m/s^2: +16 % load)
    arm_ramp_s: float = 0.10
    #: ticks over which the feedforward of an arm acceleration decays (design)
    arm_ff_ticks: int = 10
    #: grip factor while the arm stops: thesis Alg. 6's k > 1; design
    k_stop: float = 1.15
    # -- hold (Algorithm 7)
    #: gain of the load servo onto the measured load, per tick: design
    load_servo_gain: float = 0.3
    #: horizontal translation speed (m/s): design
    translate_speed_mps: float = 0.05
    #: share of the hold (its end) in which the weight is measured
    weigh_share: float = 0.5
    # -- replacement and unloading (Algorithm 8)
    replace_speed_mps: float = 0.05
    #: table contact: measured load below (1 - table_drop) x held weight (and at least
    #: table_drop_n below it) once the arm has come down half the lift: design (the
    #: arm's start dips the load by m a, 13 % at its 1.3 m/s^2 peak, before that gate;
    #: a resting object takes the digits' damping, 10 N s/m x 0.05 m/s per digit)
    table_drop: float = 0.10
    table_drop_n: float = 0.10
    #: load after table contact as a share of itself: thesis "about 80 %" reduction
    k_table: float = 0.2
    #: wait after table contact (s): thesis "a short delay"; design
    settle_s: float = 0.05
    #: extra travel below the lift height before the table is taken as reached (m)
    replace_overtravel_m: float = 0.012
    unload_s: float = 0.10
    ungrip_s: float = 0.15
    #: longest wait for the pads to leave after the grip reached 0 (s)
    release_wait_s: float = 0.5
    # -- giving up (no lift-off within the loading bounds)
    #: the object may be off the table (carried by the digits' load, or squeezed up a
    #: tapered face) when the controller gives up: it keeps the grip it has, brings the
    #: arm back down to where it started, eases the load to 0 over this time (the digits
    #: and the object sink onto the table) and opens only once the table carries the
    #: object (the measured load below table_drop_n) or after giveup_wait_s (design)
    giveup_lower_s: float = 0.6
    giveup_wait_s: float = 0.5
    #: when the load is 0 and the digits still carry the object (at their lower stop),
    #: the arm goes down at replace_speed_mps by at most this much (m): the digits'
    #: vertical travel (sim/world.py Z_TRAVEL_M)
    giveup_descent_m: float = 0.03
    # -- Test Slip / Slip Correction
    #: ticks the excess (below) must stay above the phase's threshold: design, against
    #: the loop estimator's false alarms (docs/ESTIMATION.md)
    slip_confirm_ticks: int = 2
    #: an excess that confirms a slip at once: design (the estimate at its ceiling)
    slip_strong_share: float = 0.97
    #: The slip test reads the share *not explained by the margin the controller holds*.
    #: A Hertzian contact loaded to a utilisation u = Q / (mu P) slides a Cattaneo-Mindlin
    #: annulus of s(u) = 1 - (1 - u)^(2/3) of its area (mindlin_share): a margin m
    #: (u = 1/(1+m)) *is* a share of 1 - (m/(1+m))^(2/3), 0.80 at m 0.1, 0.57 at 0.4.
    #: Per digit the controller expects s(u) with u from what it has: its fingertip
    #: wrench (tangential |(F_x, F_z)| over the grip-axis force |F_y|) times the slip
    #: ratio it uses for the face (the friction estimate as corrected, shaped for the
    #: surface angle: GF/LF at slip). The excess is the part of the stick zone that
    #: margin leaves, 1 - s(u), that the estimate says slides: (share - s(u)) /
    #: (1 - s(u)); a slip (mu lower than the controller believes) is an excess of at
    #: least slip_threshold (steady hold) or slip_threshold_moving (rise, translation,
    #: replacement). Relative to the stick zone because a gross slip (share 1) must
    #: stand out of the held margin's annulus whatever the margin: at s(u) 0.6 the
    #: alarm is a share of 0.9, at 0.8 (m 0.1) 0.95. Design: measured on the standard
    #: suite with the in-loop model (docs/CONTROL.md, "The hold's slip rule"): a fixed
    #: excess of 0.2 (half the stick zone at s(u) 0.6) median margin 0.41, 0.3 0.38,
    #: 0.75 of the stick zone 0.37 (0.35 with slip_fall_share), 0 drops each (the heavy
    #: blocks' held annulus, read 0.8-0.9, was corrected at the lower ones)
    slip_threshold: float = 0.75
    slip_threshold_moving: float = 0.75
    #: the stick share the excess is relative to at least (a controller expecting its
    #: whole contact to slide still alarms on an estimate above that): design
    slip_stick_min: float = 0.05
    #: an efference copy of the controller's own falling grip: while its grip fell faster
    #: than slip_fall_rate_nps over the last gate_ticks, the expected share is at least
    #: slip_fall_share. A falling grip un-flattens the curved pad and slides its edge
    #: whatever the margin: measured in the suite's traces (docs/CONTROL.md, "The hold's
    #: slip rule"), a grip falling at the lifted 1 N/s on 10-14 N slides 75-87 % of the
    #: pad within 0.1-0.2 s at a utilisation of about 0.55 (Cattaneo-Mindlin: 0.41), and
    #: the estimate reads 0.9-0.97; a gross slip (share 1) still stands out by the whole
    #: stick zone. Design: 0.85 (the top of that range); the rate half the lifted 1 N/s
    #: (the hold's margin search on light objects falls slower). Not once a roll was
    #: sensed (slide_engaged): then no share is explained (expected 0), because the
    #: object moving in the grasp slides the pads whatever the margin (measured: without
    #: it silk/sandpaper faces rolled out under noise x2, vision_wrong, vision_missing)
    slip_fall_share: float = 0.85
    slip_fall_rate_nps: float = 0.5
    #: confirmation ticks while moving (design)
    slip_confirm_ticks_moving: int = 3
    #: the steady hold's margin search ends when the estimate reaches the share of this
    #: margin, s(1/(1 + m)) (0.80 at 0.10): the lower end of people's safety margins
    #: (10-40 %, Johansson & Westling 1984; thesis §2.5). The skin then says the grip
    #: is at the band's edge whatever the friction estimate believed; the hold keeps the
    #: margin it had plus hold_margin_step and stops decaying (design)
    hold_band_margin: float = 0.10
    hold_margin_step: float = 0.05
    #: the hold counts as steady (slip_threshold) this long after the arm stopped and
    #: while it does not translate; before, slip_threshold_moving (design)
    hold_settle_s: float = 0.30
    #: largest ratio increase of one correction, x (1 + slip_gain) (the correction is
    #: u(share) / u(expected), _correct; thesis GF x (1 + intensity + margin)): design
    slip_gain: float = 0.5
    #: the slip estimate is trusted only at grips of at least this (N): the lowest grip
    #: of its training lifts (the scripted lift's 0.8 N preload, estimation/loopdata.py);
    #: below it the loop model reads 0.9-0.98 with no slip at all (measured,
    #: docs/CONTROL.md)
    slip_min_grip_n: float = 0.8
    slip_step_min: float = 0.10
    #: grip burst of a correction, factor and duration: thesis 2 x k_SlipIntensity,
    #: 0.75 <= k <= 1 applied to the increment here (design: a milder 1.3)
    slip_burst_gain: float = 1.0
    slip_burst_s: float = 0.05
    #: a digit ignores new slips this long after a correction (s): design
    slip_refractory_s: float = 0.12
    #: once lifted, a correction's ratio increase is transient: after the refractory
    #: period it decays toward the digit's base ratio with this time constant (s), and
    #: only a step of slip_step_min stays in the base (and in memory). Humans' grip
    #: settles back after a slip to the slip ratio x margin (Johansson & Westling 1984);
    #: the estimator's false alarms in the hold otherwise ratchet the margin (measured:
    #: 0.59 median over the standard suite without it, docs/CONTROL.md). Design.
    hold_relax_s: float = 0.5
    #: in the steady hold the margin on the slip ratio decays from safety_margin toward
    #: hold_margin_min with the time constant hold_margin_decay_s until the skin reads
    #: the share of hold_band_margin (the search ends there, hold_margin_step above): the
    #: hold's grip settles toward the slip ratio as people's does in a static hold (the
    #: grip decays until the skin signals incipient slip; Johansson & Westling 1984,
    #: thesis §2.5), so the margin is found by the skin rather than fixed. Design
    #: values; the in-grasp estimate errs low (docs/CONTROL.md), margin on top of this.
    hold_margin_min: float = 0.05
    hold_margin_decay_s: float = 1.0
    #: correction latency (ticks): 0 (a robot need not wait; humans take ~70 ms,
    #: Johansson & Westling 1984)
    slip_delay_ticks: int = 0
    # -- the afferent stream's health (control/afferent_check.py), judged at the preload's
    #: end from the grasp's own contact: the spike stream's lag behind the taxels and the
    #: type I classes that fired no spike. The estimators are networks trained on aligned,
    #: complete streams; on a late or incomplete one they still answer, wrongly (measured,
    #: docs/CONTROL.md "Partial failures the controller senses": spikes 2 ticks late, the
    #: friction estimate reads mu 0.6-1.0 for silk and the mu 0.2 blocks, and the slip
    #: share 0.1-0.3 while the pads slide off; FA-I silent, mu 0.01 for every object).
    #: Then, as a hand with numbed fingertips grips with a larger margin (Johansson &
    #: Westling 1984; Augurelle et al. 2003), the controller uses neither estimate: no
    #: friction estimate (memory, else impaired_prior_mu; no ratio cap from it) and no slip
    #: share once lifted, so no slip correction and no margin search in the steady hold
    #: (no decay below safety_margin: the search lowers the grip until the skin reads
    #: incipient slip, which needs a skin that reads it in time). Measured with the spikes
    #: 2 ticks late: the share read 0.01-0.04 while the silk 50 g block slid out of the
    #: hold, and 0.9-1.0 on the still wood 1 kg block, whose corrections ratcheted the
    #: grip to 48 N and rolled it at the replacement (docs/CONTROL.md). What still senses
    #: slip is the fingertip wrenches: the loading's grip probe and the in-grasp roll.
    #: The mu assumed then without memory: the slipperiest face the controller must expect
    #: (the standard suite's mu 0.2 blocks; config/materials.yaml's slipperiest catalogue
    #: material is wet glass, 0.25). prior_mu's 0.4 relies on the slip loop to catch the
    #: slipperier faces, and a late or incomplete stream does not (measured: at 0.4 the
    #: silk 50 g block slid out of the hold with the estimate reading 0.01-0.04 while the
    #: pads slid, and the mu 0.3 face of plastic/mu 0.3 slid in loading, docs/CONTROL.md)
    impaired_prior_mu: float = 0.2
    #: The largest lag (ticks) at which the stream counts as aligned: 0 (the training's)
    spike_lag_max_ticks: int = 0
    #: spikes above the approach's mean that make a digit's contact onset (design, see
    #: AfferentCheckParams.onset_spikes: exact lags on the whole suite with 8)
    afferent_onset_spikes: int = 8
    # -- the in-grasp slide (control/slide.py): the object rolling in the grasp, sensed
    #: from where the contacts sit on the pads (the fingertip wrenches' moment)
    #: the pad's radius (m): the hand's own fingertip (docs/SIM.md, SkinConfig.radius_m)
    pad_radius_m: float = PAD_RADIUS_M
    #: differential contact shift on the pads that is a slide (m), its confirmation
    #: ticks and the further growth that is another slide event: design (0.3 mm is a
    #: 0.7 degree roll; holds that do not roll stay below 0.01 mm, the mu 0.25 cup at
    #: 0.19 mm; the soak's drop passes it 0.35 s before the object rolls out,
    #: docs/CONTROL.md)
    slide_shift_m: float = 3e-4
    slide_confirm_ticks: int = 2
    slide_step_m: float = 3e-4
    #: on a slide, the digits' loads part by slide_gain x grip x the sensed roll (rad)
    #: (thumb minus finger: a couple that turns the object back upright) for the rest of
    #: the rise and hold. The squeeze's own couple on a rolled object is about 3.7 x grip x roll
    #: (2 (w/2 + R) / (w/2) for a 57 mm block); the contacts' tangential stiffness adds
    #: to it. Design: measured on the soak's drop, the roll stays below 1 degree for
    #: 0.5-5.5 x grip per rad; 11 oscillates (docs/CONTROL.md). 0: no servo
    slide_gain: float = 2.0
    #: a slide whose differential contact shift passed this (m) is reported in the
    #: result's reason and keeps the lift out of memory (its held weight was measured on
    #: a moving object): design, 1 mm = a 2.3 degree roll
    slide_report_m: float = 1e-3
    # -- torque loads (thesis §2.11, §4.3; control/torsion.py): from the lift-off on, the
    #: torsion each contact carries (read from its fingertip wrench) needs a grip of its
    #: own (thesis eq. 4.2, Lubkin's moment), combined with the linear load's on an
    #: ellipse. Margin on the torsion: it must exceed mu_s/mu_d - 1 of the skin on the
    #: object (catalogue: 0.11-0.25, config/materials.yaml), so that a contact already
    #: turning, whose moment has fallen to its sliding (mu_d) limit, still reads a
    #: torsion needing more grip than it has: the grip then climbs until the turning
    #: stops. At 0.2 the 20 mm offset plastic block (mu_s/mu_d 1.2) turned 9-86 degrees
    #: with the rate below; at 0.4, 5-9 degrees over 25-80 N/s (docs/CONTROL.md). Kept
    #: through the hold: the hold's margin search follows the slip estimate, which reads
    #: the taxels' linear shear, not a rotational slip. Design
    torsion_margin: float = 0.4
    #: the torsion's part of the grip rises this fast (N/s), and while it lags the arm's
    #: rise waits for it: the torque of an off-centre mass arrives in the 0.1-0.2 s the
    #: object takes to leave its support, which grip_rate_up_nps would take seconds to
    #: answer (the 0.4 kg block with its mass 15 mm off the grip axis needs 4.4 -> 12 N).
    #: Design, of the order of people's fastest grip-force rates in loading and slip
    #: responses (tens of N/s, Johansson & Westling 1984); 25-80 gave the same holds.
    #: 0: no torsion rule (the grip law ignores the torque)
    torsion_rate_up_nps: float = 40.0
    #: the hand's pad for eq. 4.2: Hertz's alpha = 3 R / (4 E*) (m^3/N) of the simulated
    #: fingertip (docs/SIM.md, SkinConfig radius_m, E, nu): the hand's own property
    pad_alpha_m3_per_n: float = PAD_ALPHA_M3_PER_N
    # -- timing
    tick_s: float = 0.010
    #: a lift that has not lifted off this long after contact gives up (s)
    loading_timeout_s: float = 9.0
    #: contact lost on a digit this many ticks while lifted: dropped
    drop_ticks: int = 2

    def validate(self) -> PhaseParams:
        for name, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise UserError(f"phase controller: {name} must be a finite number >= 0, "
                                f"got {v!r}")
        if not 0.0 <= self.k_ann <= 1.0 or not 0.0 < self.k_mec <= 1.0:
            raise UserError("phase controller: k_ann must be in [0, 1] and k_mec in (0, 1]")
        if self.load_share_by_friction > 1.0:
            raise UserError("phase controller: load_share_by_friction must be in [0, 1]")
        if not 0.0 < self.slip_stick_min <= 1.0:
            raise UserError("phase controller: slip_stick_min must be in (0, 1]")
        if self.afferent_onset_spikes < 1:
            raise UserError("phase controller: afferent_onset_spikes must be >= 1 (0 would "
                            "take a silent tick for the contact's onset)")
        if self.taper_cap_mu_error >= 1.0:
            raise UserError("phase controller: taper_cap_mu_error must be in [0, 1)")
        # divisors (a ramp's length, a speed, a tick): 0 has no meaning for them
        for name in _POSITIVE:
            if getattr(self, name) <= 0:
                raise UserError(f"phase controller: {name} must be > 0, got "
                                f"{getattr(self, name)!r}")
        return self


#: PhaseParams fields the controller divides by (or, for the friction priors, inverts)
_POSITIVE = ("prior_mu", "impaired_prior_mu", "tick_s", "lift_speed_mps",
             "replace_speed_mps", "translate_speed_mps", "load_time_s", "burst_rise_s",
             "arm_ramp_s")


def mindlin_share(u: float) -> float:
    """Slipping share of a Hertzian contact at utilisation u = Q / (mu P) (Cattaneo-Mindlin).

    s = 1 - (1 - u)^(2/3) for a monotonic tangential load (Johnson, Contact Mechanics
    §7.2: the stick radius c = a (1 - u)^(1/3)); u clipped to [0, 1].
    """
    u = min(max(float(u), 0.0), 1.0)
    return 1.0 - (1.0 - u) ** (2.0 / 3.0)


def mindlin_utilisation(share: float) -> float:
    """The utilisation Q / (mu P) at which a Hertzian contact slides ``share`` (inverse)."""
    s = min(max(float(share), 0.0), 1.0)
    return 1.0 - (1.0 - s) ** 1.5


def ease(x: float) -> float:
    """Minimum-jerk ease 0 -> 1 on x in [0, 1] (bell-shaped rate, peak at x = 0.5)."""
    x = min(max(x, 0.0), 1.0)
    return x * x * x * (10.0 + x * (6.0 * x - 15.0))


def _flat_ratio(shaped: float, alpha_rad: float) -> float:
    """Inverse of :func:`shape_ratio`: the flat-face slip ratio behind a tapered one."""
    c, s = math.cos(alpha_rad), math.sin(alpha_rad)
    # shaped = (SR c + s) / (c - SR s)  =>  SR = (shaped c - s) / (c + shaped s)
    return max((shaped * c - s) / (c + shaped * s), 1e-3)


def law_ratio(slip_ratio: float, alpha_rad: float, margin: float, friction_margin: float,
              cap_shaped: float, max_ratio: float) -> float:
    """The grip law's ratio GF/LF for a flat slip ratio on a face at ``alpha_rad``.

    (1 + margin) x the shaped ratio (:func:`shape_ratio`, at most ``cap_shaped``); on a
    face narrowing upward (alpha > 0) at least the shaped ratio of a face
    ``friction_margin`` slipperier, shape_ratio((1 + friction_margin) x slip_ratio), at
    most (1 + max(margin, friction_margin)) x ``cap_shaped`` (PhaseParams
    ``taper_friction_margin``). Flat and widening faces: the first alone.
    """
    shaped = min(shape_ratio(slip_ratio, alpha_rad, max_ratio), cap_shaped)
    r = (1.0 + margin) * shaped
    if alpha_rad > 0.0 and friction_margin > 0.0:
        top = (1.0 + max(margin, friction_margin)) * cap_shaped
        floor = shape_ratio((1.0 + friction_margin) * slip_ratio, alpha_rad, top)
        r = max(r, min(floor, top))
    return r


def law_flat_ratio(ratio: float, alpha_rad: float, margin: float,
                   friction_margin: float) -> float:
    """Inverse of :func:`law_ratio` (caps aside): the flat slip ratio behind a law's GF/LF."""
    sr = _flat_ratio(ratio / (1.0 + margin), alpha_rad)
    if alpha_rad > 0.0 and friction_margin > 0.0:
        # the law is the larger of two rising functions of SR: its inverse the smaller
        sr = min(sr, _flat_ratio(ratio, alpha_rad) / (1.0 + friction_margin))
    return sr


def face_friction(force, alpha_rad: float, digit: int) -> float:
    """Tangential over normal force of a fingertip wrench in its grip face's frame.

    ``force``: the force of the object on digit ``digit`` (0 thumb on the -y face, 1
    finger on the +y face; world frame); the face's outward normal tilts up by
    ``alpha_rad`` (the percept's surface angle): (0, -/+cos a, sin a). NaN without a
    wrench or under 0.5 N of normal force. A contact sliding whole reads its friction.
    """
    if force is None:
        return math.nan
    f = np.asarray(force, dtype=np.float64)
    n = np.array([0.0, (-1.0 if digit == 0 else 1.0) * math.cos(alpha_rad),
                  math.sin(alpha_rad)])
    fn = float(f @ n)
    if fn < 0.5:
        return math.nan
    return float(np.linalg.norm(f - fn * n)) / fn


def shape_ratio(slip_ratio: float, alpha_rad: float, max_ratio: float) -> float:
    """Thesis §4.4: HF/VF = (SR cos a + sin a) / (cos a - SR sin a) for surface angle a.

    ``slip_ratio`` = SR = 1/mu of flat parallel faces; ``max_ratio`` when the face
    cannot carry load (cos a <= SR sin a).
    """
    c, s = math.cos(alpha_rad), math.sin(alpha_rad)
    den = c - slip_ratio * s
    if den <= 0:
        return max_ratio
    return min(max_ratio, (slip_ratio * c + s) / den)


class _ArmMove:
    """A raised-cosine velocity profile covering ``distance`` at up to ``speed``."""

    def __init__(self, distance: float, speed: float, ramp: float, tick: float) -> None:
        self.sign = 1.0 if distance >= 0 else -1.0
        d = abs(distance)
        # cruise time so that the ramps (each covering speed*ramp/2) plus cruise = d
        self.ramp = min(ramp, d / speed) if d > 0 else 0.0
        self.speed = d / max(self.ramp, 1e-9) if d < speed * ramp else speed
        cruise = (d - self.speed * self.ramp) / self.speed if self.speed > 0 else 0.0
        self.total = 2 * self.ramp + max(cruise, 0.0)
        self.t = 0.0
        self.tick = tick

    def velocity(self) -> float:
        """Velocity of the next tick (advances the profile)."""
        t = self.t + 0.5 * self.tick
        self.t += self.tick
        if self.total <= 0 or t >= self.total:
            return 0.0
        r = min(t, self.total - t) / self.ramp if self.ramp > 0 else 1.0
        w = 1.0 if r >= 1.0 else 0.5 - 0.5 * math.cos(math.pi * r)
        return self.sign * self.speed * w

    @property
    def stopping(self) -> bool:
        """In the final deceleration ramp (and a tick before it)."""
        return self.t >= self.total - self.ramp - self.tick

    @property
    def finished(self) -> bool:
        return self.t >= self.total


@dataclass
class _Digit:
    """Per-digit state: slip ratio in use (GF/LF_d at slip, before margin), slips."""

    ratio_slip: float = 1.0 / 0.4
    #: ceiling of ratio_slip (ratio_cap_factor x the estimate's ratio, else max_ratio)
    cap: float = 20.0
    #: ceiling of the shaped ratio (shape_ratio of ratio_slip, surface angle)
    cap_shaped: float = 20.0
    #: what memory is told: ratio_slip without the probes' increments
    ratio_mem: float = 1.0 / 0.4
    #: what ratio_slip relaxes to once lifted (the fused ratio, the probes' increments,
    #: slip_step_min per correction)
    ratio_base: float = 1.0 / 0.4
    above: int = 0
    #: ticks the estimate has read the hold band's share (hold_band_margin)
    at_band: int = 0
    refractory_until: float = -1.0
    pending: list[tuple[int, float, float]] = field(default_factory=list)
    slips: int = 0
    #: the shaped ratio of the sliding friction a probe measured (0: none; a floor of
    #: the law, ``slide_measure_share``)
    ratio_kinetic: float = 0.0


def _median_pair(rows: list[tuple[float, float]]) -> list[float] | None:
    """Medians of (estimate, expected share) over the steady hold's ungated ticks."""
    if not rows:
        return None
    a = np.asarray(rows, dtype=np.float64)
    return [float(np.median(a[:, 0])), float(np.median(a[:, 1]))]


class PhaseController:
    """The thesis's phase controller (see the module docstring)."""

    name = "phase"

    def __init__(self, params: PhaseParams | None = None,
                 preload: PreloadParams | None = None) -> None:
        self.params = (params or PhaseParams()).validate()
        self.preload_params = (preload or PreloadParams()).validate()
        self._done = True
        self._outcome = REJECTED
        self._reason = "not started"
        self.phase = INIT

    # ----------------------------------------------------------------- protocol
    @property
    def done(self) -> bool:
        return self._done

    def start(self, goal: LiftGoal, percept: ObjectPercept, prior: MemoryPrior) -> GripCommand:
        p = self.params
        self._reset_state()
        try:
            self.goal = goal.validate()
        except UserError as exc:
            self._finish(REJECTED, str(exc))
            self.phase = DONE
            return GripCommand()
        self.percept = percept
        self.prior = prior
        # Algorithm 2: expected weight from size x density (low density when unknown)
        vol = float(np.prod(percept.size_m))
        same = prior.last_visual_id is not None and prior.last_visual_id == percept.visual_id
        if same and prior.last_weight_n:
            self.weight_est = float(prior.last_weight_n)
            self.weight_source = "last object"
        elif prior.density_kg_m3:
            self.weight_est = vol * float(prior.density_kg_m3) * GRAVITY_MPS2
            self.weight_source = "memory density"
        else:
            self.weight_est = vol * p.low_density_kg_m3 * GRAVITY_MPS2
            self.weight_source = "low density"
        if same and prior.last_force_ratio:
            self.ratio_memory = tuple(float(r) for r in prior.last_force_ratio)
            self.memory_source = "last object"
        elif prior.force_ratio:
            self.ratio_memory = (float(prior.force_ratio),) * 2
            self.memory_source = "material"
        else:
            self.ratio_memory = None
            self.memory_source = None
        self.preload = Preload(self.preload_params)
        self.phase = APPROACH
        self._done = False
        self.grip = self.preload.first_command()
        self.loads = [0.0, 0.0]
        self.vel = (0.0, 0.0, 0.0)
        self.phases.append(APPROACH)
        return self._command()

    def step(self, obs: Observation) -> TickOutput:
        if self._done:
            return TickOutput(self._command(), self.phase)
        p = self.params
        self.tick, self.t = obs.tick, obs.t
        self.events = []
        sense = self._sense(obs)
        self.last_sense = sense
        handler = {APPROACH: self._preload_step, PRELOAD: self._preload_step,
                   LOADING: self._loading_step, TRANSITIONAL: self._transitional_step,
                   HOLD: self._hold_step, REPLACE: self._replace_step,
                   UNLOADING: self._unloading_step, RELEASE: self._release_step}[self.phase]
        if self.phase in (LOADING, TRANSITIONAL, HOLD, REPLACE):
            self._test_slip(sense)
        if self.phase in (TRANSITIONAL, HOLD) and self._lost_contact(sense):
            self._drop()
        else:
            handler(obs, sense)
        if not self._done and self.phase not in (APPROACH, PRELOAD, UNLOADING, RELEASE):
            want, want_lin = self._grip_law()
            down = p.grip_rate_down_lifted_nps if self.phase in (TRANSITIONAL, HOLD, REPLACE) \
                else p.grip_rate_down_nps
            # the grip is the linear law's, rate limited as ever (grip_rate_up_nps),
            # plus the torsion's part of the law (want - want_lin), which rises at
            # torsion_rate_up_nps; while that part lags the arm's rise waits for it
            # (_transitional_step)
            up, down = p.grip_rate_up_nps * p.tick_s, down * p.tick_s
            extra = max(want - want_lin, 0.0)
            r = self.torsion_reserve
            base = self.grip - r
            base = min(max(want_lin, base - down), base + up)
            r = min(extra, r + p.torsion_rate_up_nps * p.tick_s) if extra >= r else \
                max(extra, r - down)
            self.torsion_reserve = r
            self.grip = min(base + r, MAX_FORCE_N)
            self.torsion_lag = r < extra - 1e-9
        else:
            self.torsion_reserve = 0.0
            self.torsion_lag = False
        self.grip_hist.append(self.grip)
        self.peak_grip = max(self.peak_grip, self.grip)
        self.max_share = max(self.max_share, max(sense["share"]))
        if not self.phases or self.phases[-1] != self.phase:
            self.phases.append(self.phase)
        cmd = self._command()
        self.arm_z += cmd.arm_velocity_mps[2] * p.tick_s      # where the arm is (efference)
        out = TickOutput(cmd, self.phase, list(self.events),
                         tuple(self._ratio_used(j) for j in range(2)), self.weight_est)
        return out

    def abort(self, reason: str) -> GripCommand:
        """Fail-safe: keep the current grip (at least the floor), stop the arm, end."""
        if not self._done or self._outcome != REJECTED:
            self.grip = max(self.grip, self.params.grip_floor_n) if self.contact_seen \
                else self.grip
            self.vel = (0.0, 0.0, 0.0)
            self._finish(ABORTED, reason)
        return self._command()

    def report(self) -> LiftReport:
        p = self.params
        mu = tuple(1.0 / d.ratio_slip for d in self.dig) if self.dig else (math.nan,) * 2
        memory = None
        last = None
        sd = getattr(self, "slide", None)
        slid = sd is not None and sd.max_differential_m >= p.slide_report_m
        reason = self._reason
        if slid and self._outcome == RELEASED:
            reason = (f"slid in the grasp: the contacts moved {1e3 * sd.max_differential_m:.1f}"
                      f" mm apart on the pads (a roll of {math.degrees(sd.max_roll_rad):.1f} deg)")
        # a friction guessed for an impaired stream (impaired_prior_mu, nothing fused and
        # no slip share to correct it) is no measurement: memory is not told it
        guessed = bool(getattr(self, "sensing_faults", [])) and \
            getattr(self, "friction_source", None) == "prior"
        if self.lifted and self._outcome in (RELEASED,) and self.weight_meas and not slid \
                and not guessed:
            material = getattr(self.percept, "material", "unknown")
            vol = float(np.prod(self.percept.size_m))
            # the probes' increments are not the material's: memory gets ratio_mem
            ratio = float(np.mean([d.ratio_mem for d in self.dig]))
            if material and material != "unknown":
                memory = {"material": material,
                          "density_kg_m3": self.weight_meas / GRAVITY_MPS2 / vol,
                          "force_ratio": ratio, "friction": 1.0 / ratio}
            last = {"visual_id": self.percept.visual_id, "material": material,
                    "force_ratio_thumb": self.dig[0].ratio_mem,
                    "force_ratio_finger": self.dig[1].ratio_mem,
                    "weight_n": self.weight_meas}
        metrics = {"weight_source": getattr(self, "weight_source", None),
                   "memory_source": getattr(self, "memory_source", None),
                   "friction_source": getattr(self, "friction_source", None),
                   "liftoff_cue": getattr(self, "liftoff_cue", None),
                   "bursts": getattr(self, "bursts", 0),
                   "slip_corrections": [d.slips for d in self.dig] if self.dig else [0, 0],
                   "slip_corrections_hold": getattr(self, "hold_slips", 0),
                   "slip_gated_ticks": getattr(self, "gated_ticks", 0),
                   "hold_margins_found": getattr(self, "margins_found", 0),
                   "hold_share_median": _median_pair(getattr(self, "hold_seen", [])),
                   "probe_slips": getattr(self, "probe_slips", 0),
                   "mu_slide": list(getattr(self, "mu_slide", (math.nan, math.nan))),
                   "memory_ignored": getattr(self, "memory_ignored", False),
                   "mu_estimate": list(getattr(self, "mu_ann", (math.nan, math.nan))),
                   "safety_margin": p.safety_margin,
                   "slide_events": sd.events if sd else 0,
                   "slide_shift_mm": 1e3 * sd.max_differential_m if sd else 0.0,
                   "slide_roll_deg": math.degrees(sd.max_roll_rad) if sd else 0.0,
                   "peak_torsion_nm": getattr(self, "peak_torsion", 0.0),
                   "torsion_waits": getattr(self, "torsion_waits", 0),
                   "afferent_lag_ticks": getattr(self, "afferent_lag", None),
                   "sensing_faults": list(getattr(self, "sensing_faults", [])),
                   "estimate_ignored": getattr(self, "estimate_ignored", False)}
        return LiftReport(
            outcome=self._outcome, reason=reason, lifted=self.lifted,
            released=self._outcome == RELEASED,
            duration_s=(self.t + p.tick_s) if self.t is not None else 0.0,
            time_to_liftoff_s=self.t_liftoff if self.t_liftoff is not None else math.nan,
            peak_grip_force_n=self.peak_grip, max_slip_share=self.max_share,
            slip_events=sum(d.slips for d in self.dig) if self.dig else 0,
            estimated_weight_n=self.weight_meas or self.weight_est or math.nan,
            friction=mu, phases=list(self.phases), memory=memory, last_object=last,
            metrics=metrics)

    # ----------------------------------------------------------------- internals
    def _reset_state(self) -> None:
        p = self.params
        self._done = False
        self._outcome = ""
        self._reason = ""
        self.phases: list[str] = []
        self.events: list[str] = []
        self.dig = [_Digit(1.0 / p.prior_mu), _Digit(1.0 / p.prior_mu)]
        self.tick = -1
        self.t: float | None = None
        self.grip = 0.0
        self.loads = [0.0, 0.0]
        self.vel = (0.0, 0.0, 0.0)
        self.peak_grip = 0.0
        self.max_share = 0.0
        self.lifted = False
        self.t_liftoff: float | None = None
        self.weight_est = math.nan
        self.weight_meas: float | None = None
        self.contact_seen = False
        self.burst_until = -1.0
        self.burst_factor = 1.0
        self.load_pause_until = -1.0
        self.hold_slips = 0
        self.gated_ticks = 0
        self.bursts = 0
        self.lost_ticks = 0
        self.accel_ff = 0.0
        self.probe: dict | None = None
        self.probe_target = 0.0
        self.probe_slips = 0
        self.deficit_offset = 0.0
        #: the sliding friction per digit the last probe measured (face_friction)
        self.mu_slide = [math.nan, math.nan]
        self.memory_ignored = False
        self.giving_up = False
        self.shares = (0.5, 0.5)
        self.margin_now = p.safety_margin
        #: the steady hold's margin floor once the skin found the band (hold_band_margin)
        self.hold_floor = 0.0
        self.margins_found = 0
        self.hold_seen: list[tuple[float, float]] = []
        self.arm_z = 0.0
        self.grip_hist: list[float] = []
        self.fa2_mean = [0.0, 0.0]
        self.fa2_var = [1.0, 1.0]
        self.fa2_n = 0
        self.arm: _ArmMove | None = None
        self.t_preload_end = 0.0
        self.slide = SlideDetector(SlideParams(
            pad_radius_m=p.pad_radius_m, shift_threshold_m=p.slide_shift_m,
            confirm_ticks=p.slide_confirm_ticks, step_m=p.slide_step_m))
        self.slide_engaged = False
        self.torsion = [0.0, 0.0]
        self.torsion_ratio = [1.0 / p.prior_mu, 1.0 / p.prior_mu]
        self.peak_torsion = 0.0
        self.torsion_reserve = 0.0
        self.torsion_lag = False
        self.torsion_waits = 0
        self.afferents = AfferentCheck(AfferentCheckParams(
            onset_spikes=p.afferent_onset_spikes, contact_n=self.preload_params.contact_n))
        #: what the afferent check found wrong at the preload's end (empty: healthy)
        self.sensing_faults: list[str] = []
        self.sensing_judged = False
        self.afferent_lag: int | None = None
        self.estimate_ignored = False

    def _finish(self, outcome: str, reason: str = "") -> None:
        self._outcome = outcome
        self._reason = reason
        self._done = True

    def _command(self) -> GripCommand:
        g = min(max(self.grip, 0.0), MAX_FORCE_N)
        lt, lf = (min(max(x, -MAX_FORCE_N), MAX_FORCE_N) for x in self.loads)
        return GripCommand(grip_force_n=g, load_force_thumb_n=lt, load_force_finger_n=lf,
                           arm_velocity_mps=self.vel)

    def _sense(self, obs: Observation) -> dict:
        """The tick's cues: contact forces, measured load, FA-II counts, slip shares."""
        fn, load, fa2, share, th, tors = [], 0.0, [], [], [], []
        for d in DIGITS:
            s = obs.digits[d]
            fn.append(contact_force(s.taxels))
            if s.wrench is not None:
                load -= float(s.wrench.force[2])
                tors.append(contact_torsion_nm(s.wrench.force, s.wrench.torque,
                                               self.params.pad_radius_m))
            else:
                tors.append(0.0)
            cls = s.units.unit_class
            spikes = s.spikes
            kinds = cls[spikes.unit_index] if len(spikes) else cls[:0]
            fa2.append(int(np.count_nonzero(kinds == FA_II)))
            if not self.sensing_judged:
                self.afferents.update(len(fn) - 1, fn[-1], cls, kinds)
            share.append(float(s.slip_share))
            th.append(self.params.slip_threshold)
        p = self.params
        burst = []
        a = 1.0 / max(1, min(self.fa2_n + 1, p.fa2_baseline_ticks))
        for j in range(2):
            m, v = self.fa2_mean[j], self.fa2_var[j]
            b = fa2[j] >= m + max(p.fa2_burst_spikes, p.fa2_burst_sd * math.sqrt(v))
            burst.append(bool(b) and self.fa2_n >= 3)
            if not b or self.fa2_n < 3:
                self.fa2_mean[j] = m + a * (fa2[j] - m)
                self.fa2_var[j] = max(1.0, v + a * ((fa2[j] - m) ** 2 - v))
        self.fa2_n += 1
        contact = [f > self.preload_params.contact_n for f in fn]
        self.torsion = tors
        self.peak_torsion = max(self.peak_torsion, max(tors))
        return {"fn": fn, "load": load, "fa2": fa2, "fa2_burst": burst, "share": share,
                "th": th, "contact": contact,
                "wrench": [obs.digits[d].wrench for d in DIGITS],
                "taxels": {d: obs.digits[d].taxels for d in DIGITS}}

    def _shares(self) -> tuple[float, float]:
        """Each digit's share of the total load (``load_share_by_friction``).

        By face friction (thesis Alg. 4's per-digit
        ratios; people load the less slippery digit more, Edin et al. 1992), so that
        both digits need the same grip: LF_d = L (1/rho_d) / sum(1/rho), rho_d the slip
        ratios fused at the preload (kept for the lift). ``load_share_by_friction`` 0:
        equal shares.
        """
        return getattr(self, "shares", (0.5, 0.5))

    def _ratio_used(self, j: int) -> float:
        """The grip law's GF/LF of digit j: the shaped slip ratio x (1 + margin).

        On a face narrowing upward at least the shaped ratio of the flat ratio x
        (1 + ``taper_friction_margin``) (a margin on the friction, :func:`law_ratio`),
        and (1 + margin) x the shaped ratio of a sliding friction a probe measured
        (``ratio_kinetic``, ``slide_measure_share``).
        """
        p = self.params
        alpha = self.percept.surface_angle_rad if hasattr(self, "percept") else 0.0
        m = getattr(self, "margin_now", p.safety_margin)
        dg = self.dig[j]
        # the sliding friction's floor keeps at least taper_friction_margin when the
        # hold's search lowers the margin (at the bare kinetic ratio a pad creeps on)
        return max(law_ratio(dg.ratio_slip, alpha, m, p.taper_friction_margin,
                             dg.cap_shaped, p.max_ratio),
                   (1.0 + max(m, p.taper_friction_margin)) * dg.ratio_kinetic)

    def _grip_law(self) -> tuple[float, float]:
        """The grip the law wants this tick, and the same without the torsion."""
        p = self.params
        if self.giving_up:
            g = min(self.giveup_grip, MAX_FORCE_N)
            return g, g                                    # kept until the release
        # feedforward of the arm's own acceleration (efference copy): the load it adds
        ff = 1.0 + max(self.accel_ff, 0.0) / GRAVITY_MPS2
        lin = [self._ratio_used(j) * max(self.loads[j], 0.0) * ff for j in range(2)]
        g_lin = g = max(p.grip_floor_n, max(lin))
        if p.torsion_rate_up_nps > 0 and self.phase in (TRANSITIONAL, HOLD, REPLACE):
            # §4.3: each digit's torsion (its wrench) needs a grip of its own, at the
            # digit's friction as it was at the lift-off (1/rho of its flat slip ratio,
            # the loading's slips included): the hold's slip corrections answer the slip
            # estimate, which reads the taxels' linear shear, and at the grips a torque
            # needs (beyond its training lifts' ~14 N) it reads false slips that would
            # ratchet the torsion's grip. Not in loading: the torque arrives as the
            # object leaves its support, and a grip rising with it there confounds the
            # lift-off probe (measured: 53 false probe slips, not lifted)
            for j in range(2):
                mu = 1.0 / max(self.torsion_ratio[j], 1e-6)
                t = torsion_grip_n((1.0 + p.torsion_margin) * self.torsion[j], mu,
                                   p.pad_alpha_m3_per_n)
                g = max(g, combined_grip_n(lin[j], t))
        return self._law_terms(g), self._law_terms(g_lin)

    def _law_terms(self, g: float) -> float:
        """The law's phase terms on a grip: the preload's relaxation, the probe, bursts."""
        p = self.params
        if self.phase == LOADING and self.t is not None:
            # the preload's press relaxes onto the law
            x = (self.t - self.t_preload_end) / p.preload_relax_s if p.preload_relax_s else 1.0
            g = max(g, self.preload_params.peak_n * (1.0 - min(max(x, 0.0), 1.0)))
        if self.phase == LOADING and self.probe is not None:
            g = max(g, self.probe_target)
        if self.t is not None and self.t < self.burst_until:
            g *= self.burst_factor
        if self.phase == TRANSITIONAL and self.arm is not None and self.arm.stopping:
            g *= p.k_stop
        return min(g, MAX_FORCE_N)

    # -- Test Slip and Slip Correction
    def _expected_share(self, j: int, sense: dict) -> float:
        """The share digit j slides at the margin the controller holds (Cattaneo-Mindlin).

        u = the digit's tangential force over its grip-axis force (its fingertip wrench)
        x the slip ratio the grip law uses for it (the estimate as corrected, shaped for
        the surface angle): u = 1 at the slip the controller believes in; the expected
        share :func:`mindlin_share` (u). Without a wrench (or under 0.5 N of grip-axis
        force): the grip law's own u = 1 / (1 + margin).
        """
        p = self.params
        dg = self.dig[j]
        alpha = self.percept.surface_angle_rad if hasattr(self, "percept") else 0.0
        ratio = min(shape_ratio(dg.ratio_slip, alpha, p.max_ratio), dg.cap_shaped)
        w = sense["wrench"][j] if "wrench" in sense else None
        if w is not None and abs(float(w.force[1])) >= 0.5:
            u = ratio * math.hypot(float(w.force[0]), float(w.force[2])) / \
                abs(float(w.force[1]))
        else:
            u = 1.0 / (1.0 + self.margin_now)
        return mindlin_share(u)

    def _test_slip(self, sense: dict) -> None:
        p = self.params
        h = self.grip_hist[-(p.gate_ticks + 1):]
        gated = len(h) > 1 and max(abs(b - a) for a, b in zip(h[:-1], h[1:], strict=True)) > \
            p.gate_rate_nps * p.tick_s
        gated = gated or self.t - self.t_preload_end < p.preload_quiet_s or \
            self.grip < p.slip_min_grip_n
        if gated:
            self.gated_ticks += 1
        if self.phase == LOADING:
            return       # loading's slip test is in _loading_step (with the load deficit)
        steady = self.phase == HOLD and self.translate.finished and \
            self.t - (self.t_hold0 + self.translate.total) >= p.hold_settle_s
        th = p.slip_threshold if steady else p.slip_threshold_moving
        if steady and p.hold_margin_decay_s > 0 and not self.sensing_faults:
            m0 = min(max(p.hold_margin_min, self.hold_floor), p.safety_margin)
            self.margin_now = m0 + (self.margin_now - m0) * math.exp(
                -p.tick_s / p.hold_margin_decay_s)
        elif not steady:
            self.margin_now = p.safety_margin
        if p.hold_relax_s > 0:
            a = math.exp(-p.tick_s / p.hold_relax_s)
            for dg in self.dig:
                if self.t >= dg.refractory_until and dg.ratio_slip > dg.ratio_base:
                    dg.ratio_slip = dg.ratio_base + (dg.ratio_slip - dg.ratio_base) * a
        band = mindlin_share(1.0 / (1.0 + p.hold_band_margin))
        # the controller's own grip falling (efference copy): the pad's edge slides; not
        # once the object was sensed rolling in the grasp (a slide: its slip is the roll's)
        rolling = bool(getattr(self, "slide_engaged", False))
        falling = len(h) > 1 and h[0] - h[-1] > p.slip_fall_rate_nps * p.tick_s * \
            (len(h) - 1) and not rolling
        for j, dg in enumerate(self.dig):
            s = sense["share"][j]
            if gated or not sense["contact"][j] or self.sensing_faults:
                s = 0.0      # (an impaired stream's share is no evidence: spike_lag_max_ticks)
            # the share the held margin explains is no slip: only the excess over it, as
            # a part of the stick zone the margin should leave (1 - expect)
            expect = self._expected_share(j, sense)
            if falling:
                expect = max(expect, min(p.slip_fall_share, 1.0))
            if rolling:
                expect = 0.0
            excess = (s - expect) / max(1.0 - expect, p.slip_stick_min)
            if steady and not gated and not self.sensing_faults:
                self.hold_seen.append((s, expect))   # (an impaired share: not a reading)
            dg.above = dg.above + 1 if excess >= th else 0
            dg.at_band = dg.at_band + 1 if steady and s >= band else 0
            if self.t < dg.refractory_until:
                continue
            confirm = p.slip_confirm_ticks if steady else p.slip_confirm_ticks_moving
            if dg.above >= confirm or excess >= p.slip_strong_share:
                dg.pending.append((self.tick + p.slip_delay_ticks, s, expect))
                dg.refractory_until = self.t + p.slip_refractory_s
            elif dg.at_band >= p.slip_confirm_ticks and self.margin_now < \
                    p.safety_margin - 1e-9:
                # the skin reads the band's lower edge: the margin search is over
                self.margin_now = min(p.safety_margin, self.margin_now + p.hold_margin_step)
                self.hold_floor = self.margin_now
                self.margins_found += 1
                self.events.append(f"margin_{DIGITS[j]}")
                dg.refractory_until = self.t + p.slip_refractory_s
            due = [x for x in dg.pending if x[0] <= self.tick]
            dg.pending = [x for x in dg.pending if x[0] > self.tick]
            for _, share, exp in due:
                self._correct(j, share, exp)

    def _correct(self, j: int, share: float, expect: float) -> None:
        """Slip Correction of digit j: the estimate ``share`` against the ``expect``-ed one.

        The slip says the face is slipperier than the ratio in use: by Cattaneo-Mindlin
        the skin's share is a utilisation u(share) = 1 - (1 - share)^(3/2) where the
        controller believed u(expect), so the ratio rises by u(share) / u(expect) (the
        friction it over-estimated), at least x (1 + slip_step_min), at most
        x (1 + slip_gain). Once lifted the rise is transient above the base
        (hold_relax_s) and slip_step_min stays.
        """
        p = self.params
        dg = self.dig[j]
        step = mindlin_utilisation(share) / max(mindlin_utilisation(expect), 1e-3)
        step = min(1.0 + p.slip_gain, max(1.0 + p.slip_step_min, step))
        dg.ratio_slip = min(dg.cap, dg.ratio_slip * step)
        if self.lifted:      # transient above the base (hold_relax_s); a small step stays
            persist = 1.0 + p.slip_step_min
            dg.ratio_base = min(dg.ratio_slip, dg.ratio_base * persist)
            dg.ratio_mem = min(dg.cap, dg.ratio_mem * persist)
        else:
            dg.ratio_base = dg.ratio_slip
            dg.ratio_mem = min(dg.cap, dg.ratio_mem * step)
        dg.slips += 1
        if self.phase == HOLD:
            self.hold_slips += 1
        self.burst_until = self.t + p.slip_burst_s
        self.burst_factor = p.slip_burst_gain
        if self.phase == LOADING:
            self.load_pause_until = self.t + p.slip_refractory_s
        self.events.append(f"slip_{DIGITS[j]}")

    def _lost_contact(self, sense: dict) -> bool:
        c = self.preload_params.contact_n
        lost = min(sense["fn"]) < c
        self.lost_ticks = self.lost_ticks + 1 if lost else 0
        return self.lost_ticks >= self.params.drop_ticks

    def _drop(self) -> None:
        self.events.append("drop")
        self.grip = 0.0
        self.loads = [0.0, 0.0]
        self.vel = (0.0, 0.0, 0.0)
        self.phase = DONE
        self._finish(DROPPED, "contact lost while lifted")

    # -- phases
    def _preload_step(self, obs: Observation, sense: dict) -> None:
        p = self.params
        grip = self.preload.update(obs.tick, sense["taxels"])
        if self.preload.state == FAILED:
            self.grip = 0.0
            self.phase = DONE
            self._finish(NOT_LIFTED, "no contact of both digits within the preload timeout")
            return
        if self.preload.contact_tick is not None:
            if not self.contact_seen:
                self.events.append("contact")
                self.t_contact = obs.t
            self.contact_seen = True
            self.phase = PRELOAD
        self.grip = grip
        if obs.friction:
            self.mu_ann = tuple(obs.friction.get(d, math.nan) for d in DIGITS)
        if self.preload.finished:
            self._fuse_ratio()
            self.phase = LOADING
            self.t_preload_end = obs.t
            self.t_load0 = obs.t
            self.load_start = 0.0
            self.load_target = p.k_mec * self.weight_est
            self.ramp_from, self.ramp_to, self.ramp_t0, self.ramp_len = \
                0.0, self.load_target, obs.t, p.load_time_s
            self.probing = False
            self.prev_total = 0.0
            self.deficit_ticks = 0
            self.deficit_offset = 0.0
            self.events.append("preload_done")

    def _fuse_ratio(self) -> None:
        p = self.params
        # the afferent stream's health (spike_lag_max_ticks): a late or incomplete stream
        # makes the estimate of this window a wrong number, not a measurement
        health = self.afferents.health()
        self.sensing_judged = True
        self.afferent_lag = health.lag_ticks
        self.sensing_faults = health.faults(p.spike_lag_max_ticks)
        mu = getattr(self, "mu_ann", None)
        ann = None
        if mu is not None and all(math.isfinite(m) and m > 0 for m in mu):
            ann = tuple(1.0 / max(m, p.mu_estimate_min) for m in mu)
            if self.sensing_faults:
                ann, self.estimate_ignored = None, True
        mem = self.ratio_memory
        if ann is not None and mem is not None and any(
                max(m / a, a / m) > p.memory_disagree_factor for a, m in zip(ann, mem,
                                                                              strict=True)):
            mem = None
            self.memory_ignored = True
        if ann is not None and mem is not None:
            ratios = tuple(p.k_ann * a + (1 - p.k_ann) * m for a, m in zip(ann, mem,
                                                                             strict=True))
            self.friction_source = "fused"
        elif ann is not None:
            ratios, self.friction_source = ann, "estimate"
        elif mem is not None:
            ratios, self.friction_source = mem, "memory"
        else:
            mu0 = p.impaired_prior_mu if self.sensing_faults else p.prior_mu
            ratios, self.friction_source = (1.0 / mu0,) * 2, "prior"
        w = [1.0 / max(r, 1e-6) for r in ratios]
        k = p.load_share_by_friction
        self.shares = tuple((1 - k) * 0.5 + k * x / sum(w) for x in w)
        for j, (dg, r) in enumerate(zip(self.dig, ratios, strict=True)):
            dg.cap = min(p.max_ratio, p.ratio_cap_factor * ann[j]) if ann is not None \
                else p.max_ratio
            # ... and the tapered-face ratio (§4.4) at most ratio_cap_factor x the
            # estimate's: near cot(alpha) the flat ratio's cap alone allows the 20 cap;
            # but never below the shaped ratio of a face taper_cap_mu_error slipperier
            # than the estimate (near the friction cone 1.5 x the shaped ratio is a
            # mu error of a few per cent)
            alpha = self.percept.surface_angle_rad
            dg.cap_shaped = min(p.max_ratio, max(
                p.ratio_cap_factor * shape_ratio(ann[j], alpha, p.max_ratio),
                shape_ratio(ann[j] / (1.0 - p.taper_cap_mu_error), alpha, p.max_ratio))) \
                if ann is not None else p.max_ratio
            dg.ratio_slip = min(dg.cap, max(r, 1.0 / 3.0))
            dg.ratio_mem = dg.ratio_base = dg.ratio_slip

    def _loading_step(self, obs: Observation, sense: dict) -> None:
        p = self.params
        total = self.loads[0] + self.loads[1]
        # Test Lift-off. The measured load (the wrenches' vertical force) stops following
        # the command either because the object moves with the digits (lift-off) or
        # because the digits slide along it (slip). A grip probe tells them apart: the
        # load is held and the grip raised by probe_gain; a sliding digit's friction
        # grows with the grip (the measured load follows it and the deficit closes), a
        # lifted object's load stays at its weight (the deficit stays).
        deficit = total - sense["load"]
        # the measured load lags a rising command by about a tick: a deficit must
        # exceed liftoff_lag_ticks of the command's rise too
        rise = max(total - self.prev_total, 0.0)
        self.prev_total = total
        need = max(p.liftoff_deficit_n, p.liftoff_deficit_share * total,
                   p.liftoff_lag_ticks * rise)
        fa2 = all(sense["fa2_burst"])
        alpha = self.percept.surface_angle_rad
        if self.probe is not None:
            self.probe["ticks"] += 1
            self.probe["fa2"] = self.probe["fa2"] or fa2
            self.probe["slide"].append(
                [face_friction(w.force if w is not None else None, alpha, j)
                 for j, w in enumerate(sense["wrench"])] + list(sense["share"]))
            if self.probe["ticks"] < p.probe_ticks:
                return
            pr, self.probe = self.probe, None
            dl = (sense["load"] - pr["load"]) / max(pr["load"], 1e-3)
            dg = (self.grip - pr["grip"]) / max(pr["grip"], 1e-3)
            follows = dl >= p.probe_follow * dg
            falls = dl < -p.probe_drop_gain * max(dg, p.probe_dg_floor)
            if deficit > need and not follows and not falls:
                self.liftoff_cue = "load+probe+fa2" if pr["fa2"] else "load+probe"
                self._liftoff(obs, sense)
            else:
                self.probe_slips += 1
                # the deficit this probe found to be sliding pads (their lag behind the
                # command) is explained: the next probe needs a deficit beyond it
                self.deficit_offset = max(deficit, 0.0)
                rows = np.asarray(pr["slide"], dtype=np.float64)
                # it slid: the ratio that holds is at least the probe's grip over the load
                for j, dgt in enumerate(self.dig):
                    held = law_flat_ratio(self.grip / max(self.loads[j], 1e-6), alpha,
                                          p.safety_margin, p.taper_friction_margin)
                    dgt.ratio_slip = min(dgt.cap, max(
                        dgt.ratio_slip * (1.0 + p.slip_step_min), held))
                    # ... and on a face narrowing upward, a contact sliding whole
                    # stops only at the shaped ratio of its sliding friction
                    # (the slip estimate is no evidence on an impaired stream)
                    if alpha > 0.0 and len(rows) and not self.sensing_faults and \
                            float(np.median(rows[:, 2 + j])) >= p.slide_measure_share:
                        mu = float(np.nanmedian(rows[:, j])) \
                            if np.isfinite(rows[:, j]).any() else math.nan
                        if math.isfinite(mu) and mu > 0.0:
                            # the ratio the digit's actuator can still use at this load
                            top = MAX_FORCE_N / max(self.loads[j], 1e-3)
                            r = shape_ratio(1.0 / mu, alpha, top)
                            if r > dgt.ratio_kinetic:   # the friction behind the floor
                                dgt.ratio_kinetic, self.mu_slide[j] = r, mu
                    dgt.ratio_base = max(dgt.ratio_base, dgt.ratio_slip)
                    dgt.slips += 1
                self.events.append("slip_loading")
                self.load_pause_until = obs.t + p.slip_refractory_s
            return
        # a falling grip (the preload relaxing) shifts the wrenches' vertical force on
        # tapered faces and lets the pads' shear relax: no deficit is read then
        h = self.grip_hist[-(p.gate_ticks + 1):]
        falling = len(h) > 1 and h[0] - h[-1] > p.gate_rate_nps * p.tick_s * (len(h) - 1)
        self.deficit_ticks = self.deficit_ticks + 1 if deficit > need + self.deficit_offset \
            and not falling else 0
        # ... and the explained part shrinks with the deficit (the pads stopped sliding)
        self.deficit_offset = min(self.deficit_offset, max(deficit, 0.0))
        if self.deficit_ticks >= 1 and total > 0:
            self.probe = {"ticks": 0, "load": max(sense["load"], 1e-3), "grip": self.grip,
                          "fa2": fa2, "slide": []}
            self.probe_target = self.grip * (1.0 + p.probe_gain)
            self.events.append("probe")
            return
        if obs.t - self.t_preload_end > p.loading_timeout_s or total >= p.max_load_n or \
                self.grip >= MAX_FORCE_N:
            self._give_up("no lift-off within the loading bounds (too heavy or slippery)")
            return
        if obs.t < self.load_pause_until:
            return
        # the load's next value: smooth ramp to k_mec x weight, then bursts
        x = (obs.t + p.tick_s - self.ramp_t0) / self.ramp_len
        target = self.ramp_from + (self.ramp_to - self.ramp_from) * ease(x)
        if x >= 1.0 and obs.t + p.tick_s - self.ramp_t0 >= self.ramp_len + \
                (p.burst_period_s - p.burst_rise_s if self.probing else 0.0):
            self.probing = True
            self.bursts += 1
            self.ramp_from = self.ramp_to
            self.ramp_to = self.ramp_to + max(p.burst_gain * self.ramp_to, p.burst_min_n)
            self.ramp_t0, self.ramp_len = obs.t, p.burst_rise_s
            self.events.append("burst")
        target = min(target, p.max_load_n)
        # the load follows the grip: no digit's load beyond what next tick's grip holds
        g_next = self.grip + p.grip_rate_up_nps * p.tick_s
        sh = self._shares()
        cap = min(g_next / (self._ratio_used(j) * sh[j]) for j in range(2))
        if target > cap:
            target = cap
            self.ramp_t0 += p.tick_s        # the profile waits for the grip
        total = max(target, self.loads[0] + self.loads[1])
        self.loads = [total * s for s in sh]

    def _liftoff(self, obs: Observation, sense: dict) -> None:
        p = self.params
        self.lifted = True
        self.torsion_ratio = [dg.ratio_slip for dg in self.dig]
        self.t_liftoff = obs.t - p.probe_ticks * p.tick_s
        self.events.append("liftoff")
        w = max(sense["load"], 0.0)
        self.loads = [w * s for s in self._shares()]
        self.weight_est = w
        self.phase = TRANSITIONAL
        self.arm = _ArmMove(self.goal.target_height_m, p.lift_speed_mps, p.arm_ramp_s, p.tick_s)
        # look ahead over the start ramp: the grip rises before the arm pulls
        self.accel_ff = p.lift_speed_mps / p.arm_ramp_s * math.pi / 2
        self._set_velocity((0.0, 0.0, self.arm.velocity()))

    def _servo_load(self, sense: dict) -> None:
        p = self.params
        total = self.loads[0] + self.loads[1]
        total += p.load_servo_gain * (max(sense["load"], 0.0) - total)
        self.loads = [total * s for s in self._shares()]

    def _set_velocity(self, v: tuple[float, float, float]) -> None:
        """Set the next arm velocity; keep its vertical acceleration for the feedforward.

        The feedforward decays over ``arm_ff_ticks`` (the grip is rate limited).
        """
        p = self.params
        a = (v[2] - self.vel[2]) / p.tick_s
        self.vel = v
        self.accel_ff = max(a, self.accel_ff * (1.0 - 1.0 / max(p.arm_ff_ticks, 1)))

    def _transitional_step(self, obs: Observation, sense: dict) -> None:
        p = self.params
        self._servo_load(sense)
        if not self.arm.finished:
            self._slide_step(obs)          # (the hold's first tick runs it in _hold_step)
        if self.arm.finished:
            self.phase = HOLD
            self.t_hold0 = obs.t
            dx, dy = self.goal.destination_m
            dist = math.hypot(dx, dy)
            self.translate = _ArmMove(dist, p.translate_speed_mps, p.arm_ramp_s * 2, p.tick_s)
            self.dir = (dx / dist, dy / dist) if dist > 0 else (0.0, 0.0)
            self.hold_end = obs.t + max(self.goal.hold_duration_s, self.translate.total + 0.2)
            self.weigh = []
            self.vel = (0.0, 0.0, 0.0)
            self.events.append("hold")
            self._hold_step(obs, sense)
            return
        if self.torsion_lag and not self.arm.stopping:
            # the object's torque grows as it leaves its support: the rise waits (its
            # profile's clock stopped) until the grip holds the torsion sensed
            self.torsion_waits += 1
            self._set_velocity((0.0, 0.0, 0.0))
            return
        self._set_velocity((0.0, 0.0, self.arm.velocity()))

    def _hold_step(self, obs: Observation, sense: dict) -> None:
        p = self.params
        self._servo_load(sense)
        self._slide_step(obs)
        v = self.translate.velocity()
        self.vel = (v * self.dir[0], v * self.dir[1], 0.0)
        span = self.hold_end - self.t_hold0
        if self.translate.finished and obs.t >= self.hold_end - p.weigh_share * span:
            self.weigh.append(max(sense["load"], 0.0))
        if obs.t + p.tick_s >= self.hold_end - 1e-9:
            self.weight_meas = float(np.median(self.weigh)) if self.weigh else \
                max(sense["load"], 0.0)
            self.phase = REPLACE
            self.lifted_height = self.goal.target_height_m
            self.arm = _ArmMove(-(self.lifted_height + p.replace_overtravel_m),
                                p.replace_speed_mps, p.arm_ramp_s, p.tick_s)
            self.descent = 0.0
            self.table_ticks = 0
            self.vel = (0.0, 0.0, self.arm.velocity())
            self.events.append("replace")

    def _slide_step(self, obs: Observation) -> None:
        """The in-grasp slide (control/slide.py) once lifted: sensed and corrected.

        The reference is the first tick of the rise (transitional) with both contacts
        read. On a slide event (the contacts moving apart on the pads: the object
        rolls) the Slip Correction restores the margin (stops the hold's search for the
        slip ratio) and the digits' loads part by ``slide_gain`` x grip x the sensed
        roll for the rest of the rise and hold, a couple that turns the object back;
        the grip law follows the more loaded digit. :meth:`report` names a slide past
        ``slide_report_m``.
        """
        p = self.params
        rd = self.slide.update({d: obs.digits[d].wrench for d in DIGITS})
        if not self.slide.started:
            self.slide.start()
            return
        if rd.slide:
            self.slide_engaged = True
            self.margin_now = p.safety_margin
            self.events.append("slide")
        if self.slide_engaged and p.slide_gain > 0:
            total = self.loads[0] + self.loads[1]
            half = 0.5 * p.slide_gain * self.grip * rd.roll_rad
            half = min(max(half, -0.45 * total), 0.45 * total)
            self.loads = [self.loads[0] + half, self.loads[1] - half]

    def _replace_step(self, obs: Observation, sense: dict) -> None:
        p = self.params
        if self.giving_up:
            self._lower_step(obs, sense)
            return
        self.descent += -self.vel[2] * p.tick_s
        w = self.weight_meas
        drop = w - sense["load"]
        fa2 = all(sense["fa2_burst"])
        near = self.descent >= 0.5 * self.lifted_height
        thr = max(p.table_drop * w, p.table_drop_n)
        hit = near and (drop > thr or (fa2 and drop > 0.5 * thr))
        self.table_ticks = self.table_ticks + 1 if hit else 0
        if self.table_ticks >= 1 or self.arm.finished:
            self.events.append("table_contact" if not self.arm.finished else "table_assumed")
            self.vel = (0.0, 0.0, 0.0)
            total = (self.loads[0] + self.loads[1]) * p.k_table
            self.loads = [total * s for s in self._shares()]
            self.phase = UNLOADING
            self.t_unload0 = obs.t
            self.unload_from = total
            self.ungrip_from = None
            return
        self.vel = (0.0, 0.0, self.arm.velocity())

    def _unloading_step(self, obs: Observation, sense: dict) -> None:
        p = self.params
        t = obs.t - self.t_unload0
        x = (t - p.settle_s) / p.unload_s if p.unload_s else 1.0
        total = self.unload_from * (1.0 - ease(x))
        self.loads = [total * s for s in self._shares()]
        self.grip = max(p.grip_floor_n, max(self._ratio_used(j) * max(self.loads[j], 0.0)
                                            for j in range(2)))
        if x >= 1.0:
            self.loads = [0.0, 0.0]
            self.phase = RELEASE
            self.t_release0 = obs.t
            self.ungrip_from = self.grip

    def _release_step(self, obs: Observation, sense: dict) -> None:
        p = self.params
        t = obs.t - self.t_release0
        x = t / p.ungrip_s if p.ungrip_s else 1.0
        self.grip = self.ungrip_from * (1.0 - ease(x))
        if x >= 1.0:
            self.grip = 0.0
            c = self.preload_params.contact_n
            if max(sense["fn"]) < c or t >= p.ungrip_s + p.release_wait_s:
                self.phase = DONE
                if self.lifted:
                    self._finish(RELEASED, "")
                else:
                    self._finish(NOT_LIFTED, self._reason or "not lifted")
                self.events.append("released")

    def _give_up(self, reason: str) -> None:
        """No lift-off: keep the grip, lower (arm and load), open only on the table."""
        self.events.append("give_up")
        self._reason = reason
        self.giving_up = True
        self.giveup_grip = self.grip
        self.giveup_load = self.loads[0] + self.loads[1]
        self.t_giveup0 = self.t
        self.giveup_descent = 0.0
        self.rest_ticks = 0
        self.probe = None
        self.phase = REPLACE

    def _lower_step(self, obs: Observation, sense: dict) -> None:
        """Giving up: arm back to its start, load eased to 0, grip kept; then release."""
        p = self.params
        t = obs.t - self.t_giveup0
        x = t / p.giveup_lower_s if p.giveup_lower_s else 1.0
        total = self.giveup_load * (1.0 - ease(x))
        self.loads = [total * s for s in self._shares()]
        vz = 0.0
        if self.arm_z > 1e-4:
            vz = -min(p.replace_speed_mps, self.arm_z / p.tick_s)
        resting = abs(sense["load"]) < p.table_drop_n
        self.rest_ticks = self.rest_ticks + 1 if resting and x >= 1.0 else 0
        waited = t >= p.giveup_lower_s + p.giveup_wait_s
        if x >= 1.0 and not resting and waited and self.giveup_descent < p.giveup_descent_m:
            vz = -p.replace_speed_mps      # the digits at their stop still carry it
        self.giveup_descent += -vz * p.tick_s if self.arm_z <= 1e-4 else 0.0
        self.vel = (0.0, 0.0, vz)
        done_lowering = self.rest_ticks >= p.liftoff_ticks + 1 or (
            waited and self.giveup_descent >= p.giveup_descent_m)
        if done_lowering and self.arm_z <= 1e-4:
            self.events.append("table_contact" if resting else "table_assumed")
            self.vel = (0.0, 0.0, 0.0)
            self.loads = [0.0, 0.0]
            self.phase = RELEASE
            self.t_release0 = obs.t
            self.ungrip_from = self.grip
