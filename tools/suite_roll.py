"""The in-process suite with the truth's roll of each object in the hold (analysis only).

``python tools/suite_roll.py [SUITE] --json OUT``: ``control/insuite.run_suite`` (the
same objects, seeds, memory and scoring as ``python -m dexgrip_ros.control.insuite``),
plus, per lift, the largest roll of the object about the grip plane's normal during the
hold, read from the world's orientation (ground truth: the controller never sees it;
the monitor only reads the world after each physics step, the commands are the suite's).
The scorer does not look at the orientation, so a block wedged diagonally between the
pads counts as held; this shows it (docs/CONTROL.md, "The in-grasp roll").
One process; ``nice -n 10`` it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np


def roll_deg(q) -> float:
    """Rotation about the world x axis (deg) of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(c) for c in q)
    return math.degrees(math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)))


def main(argv: list[str] | None = None) -> int:
    import dexgrip_ros.control.insuite as ins
    import dexgrip_ros.sim.world as world_mod
    from dexgrip_ros.control.phase import HOLD, PhaseController
    from dexgrip_ros.control.suite import summary_table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file", nargs="?", default="config/suites/standard.yaml")
    ap.add_argument("--json", default=None, help="write the rows and summary here")
    ap.add_argument("--bound-deg", type=float, default=5.0, help="a roll counted past this")
    ap.add_argument("--limit", type=int, default=None, help="only the first N objects")
    args = ap.parse_args(argv)

    last: dict = {}
    real = world_mod.GripperWorld.step

    def step(self, cmd):
        r = real(self, cmd)
        last["q"] = r.object_orientation
        return r

    world_mod.GripperWorld.step = step
    rolls: list[float] = []

    class Watched(PhaseController):
        def start(self, goal, percept, prior):
            self.q0 = None
            self.max_roll = 0.0
            return super().start(goal, percept, prior)

        def step(self, obs):
            if self.q0 is None and "q" in last:
                self.q0 = roll_deg(last["q"])
            if self.phase == HOLD:
                d = (roll_deg(last["q"]) - self.q0 + 180.0) % 360.0 - 180.0
                self.max_roll = max(self.max_roll, abs(d))
            out = super().step(obs)
            if self.done:
                rolls.append(self.max_roll)
            return out

    ins.make_controller = lambda name, truth, params: Watched(params)
    out = ins.run_suite(args.file, ["phase"], verbose=True, limit=args.limit)
    for r, ro in zip(out["results"], rolls, strict=True):
        r["truth_max_roll_deg"] = ro
    print(summary_table(out["summary"]))
    past = [(r["object"], r["truth_max_roll_deg"]) for r in out["results"]
            if r["truth_max_roll_deg"] > args.bound_deg]
    print(f"rolled more than {args.bound_deg:g} deg in the hold (truth): {len(past)}/"
          f"{len(rolls)}" + "".join(f"\n  {n}: {d:.1f} deg" for n, d in past))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, default=lambda o: o.item() if isinstance(o, np.generic)
                      else str(o), indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
