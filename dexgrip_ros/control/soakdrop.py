"""The closed-loop soak's unseen drop replayed in process (``-m dexgrip_ros.control.soakdrop``).

``dexgrip soak --driver closed-loop`` (seed 0) lifted a 261 g wet-glass block as its lift
38, the controller reported ``released`` and the scorer a drop (docs/ROBUSTNESS.md,
docs/CONTROL.md "A drop the controller does not see"). The soak's objects and lift
seeds come from :func:`dexgrip_ros.graph.soak.object_sequence`; its memory is
memory_node's, here a temporary :class:`~dexgrip_ros.memory.MemoryStore` read before and
updated after each lift as controller_node does (faultstudy's :func:`prior_from_store`,
:func:`remember`).

Two ways to replay it, both through :func:`~dexgrip_ros.control.closedloop.run_lift`:

* :func:`soak_drop_lift`: lift 38 alone, from its object, its lift seed and the memory
  prior the sequence had built by then (:data:`SOAK_DROP`, the values
  :func:`replay_sequence` reads; one lift, seconds);
* :func:`replay_sequence`: the whole sequence up to a lift with one memory (about a
  second of CPU per lift), which also returns each lift's prior.

Scored from the world's truth (:func:`dexgrip_ros.control.scoring.score`); the
controller reads only what a hand has.
"""

from __future__ import annotations

import argparse
import sys

from dexgrip_ros.control.api import LiftGoal, MemoryPrior

#: Lift 38 of the closed-loop soak, seed 0: the object (``random_object``'s dict), its
#: lift seed, and the memory prior of lifts 0-37 (five wet-glass lifts, the last object
#: a wood block). Read by ``replay_sequence(0, 39)`` (test_soakdrop checks it still is).
SOAK_DROP = {
    "lift": 38,
    "soak_seed": 0,
    "object": {"material": "wet_glass", "mass_kg": 0.26099711683439075,
               "size_m": [0.059653631919741414, 0.05741072288122166, 0.06261081665645166],
               "surface_angle_deg": 0.0, "visual_id": "wet_glass_soak"},
    "lift_seed": 1747051098,
    "prior": {"density_kg_m3": 1362.316377848316, "force_ratio": 5.45662678417302,
              "friction": 0.18359551653007664, "lift_count": 5,
              "last_visual_id": "wood_soak",
              "last_force_ratio": (2.0849167098496313, 2.1735262346488495),
              "last_weight_n": 3.8851951636962205},
}


def soak_drop_spec():
    """Lift 38's object as an ObjectSpec."""
    from dexgrip_ros.core.materials import load_materials
    from dexgrip_ros.core.objects import ObjectSpec

    return ObjectSpec.from_dict(dict(SOAK_DROP["object"]), load_materials())


def soak_drop_lift(controller=None, goal: LiftGoal | None = None, **kw):
    """Lift 38 alone (its object, seed and memory prior): a LoopResult.

    ``controller``: default a fresh PhaseController; ``goal``: the soak's
    ``LiftGoal()``; ``kw`` go to :func:`run_lift`.
    """
    from dexgrip_ros.control.closedloop import run_lift
    from dexgrip_ros.control.phase import PhaseController

    prior = MemoryPrior(**SOAK_DROP["prior"])
    return run_lift(controller or PhaseController(), soak_drop_spec(), goal or LiftGoal(),
                    prior, seed=SOAK_DROP["lift_seed"], **kw)


def replay_sequence(seed: int = 0, lifts: int = 39, make_controller=None, log=None) -> list:
    """The soak's first ``lifts`` lifts in process with one memory.

    Returns per lift ``(index, spec, lift_seed, prior, LoopResult)``;
    ``make_controller()`` makes each lift's controller (default PhaseController);
    ``log(line)`` gets one line per lift.
    """
    from dexgrip_ros.control.closedloop import percept_of, run_lift
    from dexgrip_ros.control.faultstudy import prior_from_store, remember
    from dexgrip_ros.control.insuite import loop_session
    from dexgrip_ros.control.phase import PhaseController
    from dexgrip_ros.control.scoring import score
    from dexgrip_ros.core.materials import load_materials
    from dexgrip_ros.graph.soak import object_sequence

    make_controller = make_controller or PhaseController
    out = []
    seq = object_sequence(seed, load_materials())
    with loop_session(seed) as (store, world):
        for i in range(lifts):
            spec, lift_seed = next(seq)
            prior = prior_from_store(store, percept_of(spec, world.reset(spec)))
            res = run_lift(make_controller(), spec, LiftGoal(), prior, seed=lift_seed,
                           world=world)
            remember(store, res.report)
            out.append((i, spec, lift_seed, prior, res))
            if log is not None:
                s = score(res.trace)
                log(f"{i:3d} {spec.material.name:<10} {spec.mass * 1e3:4.0f} g "
                    f"{spec.surface_angle_deg:+5.1f} deg  {res.report.outcome:<10} "
                    f"scorer: dropped={int(bool(s['dropped']))} "
                    f"released={int(bool(s['released']))}  {res.report.reason}")
    return out


def main(argv: list[str] | None = None) -> int:
    import json

    from dexgrip_ros.control.phase import PhaseController, PhaseParams
    from dexgrip_ros.control.scoring import score

    ap = argparse.ArgumentParser(prog="python -m dexgrip_ros.control.soakdrop",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--sequence", action="store_true",
                    help="replay the soak's lifts 0-38 with one memory (not only lift 38)")
    ap.add_argument("--slide-gain", type=float, default=None,
                    help="PhaseParams.slide_gain (0: the slide is sensed, not corrected)")
    args = ap.parse_args(argv)
    params = PhaseParams() if args.slide_gain is None else PhaseParams(
        slide_gain=args.slide_gain)

    def make():
        return PhaseController(params)

    if args.sequence:
        res = replay_sequence(SOAK_DROP["soak_seed"], SOAK_DROP["lift"] + 1, make,
                              log=lambda line: print(line, file=sys.stderr, flush=True))[-1][-1]
    else:
        res = soak_drop_lift(make())
    s = score(res.trace)
    m = res.report.metrics
    print(json.dumps({"outcome": res.report.outcome, "reason": res.report.reason,
                      "scorer_dropped": bool(s["dropped"]), "scorer_released": bool(s["released"]),
                      "hold_safety_margin": s["hold_safety_margin"],
                      "peak_grip_force_n": s["peak_grip_force_n"],
                      **{k: m[k] for k in ("slide_events", "slide_shift_mm", "slide_roll_deg")}},
                     indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
