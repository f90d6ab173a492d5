#!/usr/bin/env python3
"""Record ``bags/scripted_lift``: the scripted lift through the node graph, as a bag.

sim_node (lockstep, 3 x 19 taxels per pad, to keep the bag small), afferent_node
and recorder_node run as processes; this process drives the lift tick by tick
with the demo's controller (``dexgrip_ros.demo.run_lift``, the scripted profile).
The recorder is stopped with SIGINT, so the bag closes complete.

    .venv/bin/python tools/record_sample_bag.py [OUTPUT_DIR]   (default bags/scripted_lift)
"""

from __future__ import annotations

import os
import random
import signal
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(101, 200)))
    from dexgrip_ros.core.materials import load_materials
    from dexgrip_ros.core.objects import ObjectSpec
    from dexgrip_ros.demo import Controller, _proc, _stop, run_lift

    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "bags" / "scripted_lift"
    if out.exists():
        sys.exit(f"record_sample_bag: {out} exists; remove it first")
    spec = ObjectSpec.from_dict({"material": "plastic"}, load_materials())
    procs = [_proc("dexgrip_ros.sim_node", "-p", "lockstep:=true", "-p", "rows:=3",
                   "-p", "cols:=19"),
             _proc("dexgrip_ros.afferent_node"),
             _proc("dexgrip_ros.recorder_node", "-p", f"output:={out}")]
    ctl = Controller()
    try:
        # every topic the nodes publish has the recorder's subscription before tick 0
        def recorded() -> bool:
            names = [n for n, _ in ctl.node.get_topic_names_and_types()
                     if ctl.node.get_publishers_info_by_topic(n)]
            return len(names) > 8 and all(
                any(ep.node_name == "recorder_node"
                    for ep in ctl.node.get_subscriptions_info_by_topic(n)) for n in names)
        ctl.spin_until(recorded, 60.0, "the recorder")
        t0 = time.monotonic()
        ticks = run_lift(ctl, spec, 10, 1e-3)
        tail = time.monotonic() + 0.5  # the last messages reach the recorder
        ctl.spin_until(lambda: time.monotonic() > tail, 2.0, "the tail")
        print(f"recorded {ticks} ticks in {time.monotonic() - t0:.1f} s into {out}")
    finally:
        ctl.close()
        procs[2].send_signal(signal.SIGINT)
        procs[2].wait(20)
        for p in procs:
            _stop(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
