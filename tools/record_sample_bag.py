#!/usr/bin/env python3
"""Record ``bags/scripted_lift``: the scripted lift through the node graph, as a bag.

sim_node (lockstep, 3 x 19 taxels per pad, to keep the bag small), afferent_node
and recorder_node run as processes; this process drives the lift tick by tick
with the lockstep client and the scripted profile (``lockstep.scripted_lift``, as
the demo does). The recorder is stopped last, with SIGINT, so the bag closes
complete.

    .venv/bin/python tools/record_sample_bag.py [OUTPUT_DIR]   (default bags/scripted_lift)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    import rclpy

    from dexgrip_ros.compose import NodeProcesses, NodeSpec, node_classes, private_domain
    from dexgrip_ros.lockstep import LockstepClient, scene_request, scripted_lift
    from dexgrip_ros.nodes import RECORDER
    from dexgrip_ros.nodeutil import make_executor

    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "bags" / "scripted_lift"
    if out.exists():
        sys.exit(f"record_sample_bag: {out} exists; remove it first")
    private_domain()
    req, spec = scene_request("plastic")
    classes = node_classes(["sim_node", "afferent_node"])
    procs = NodeProcesses([
        NodeSpec(classes["sim_node"], {"lockstep": True, "rows": 3, "cols": 19}),
        NodeSpec(classes["afferent_node"]),
        NodeSpec(RECORDER.load(), {"output": str(out)})])     # last: it stops last
    rclpy.init()
    node = rclpy.create_node("sample_bag_controller")
    executor = make_executor()
    executor.add_node(node)
    client = LockstepClient(node, executor)
    try:
        client.reset_scene(req)
        client.wait_ready(60.0)

        def recorded() -> bool:  # every topic the nodes publish has the recorder's reader
            names = [n for n, _ in node.get_topic_names_and_types()
                     if node.get_publishers_info_by_topic(n)]
            return len(names) > 8 and all(
                any(ep.node_name == RECORDER.name
                    for ep in node.get_subscriptions_info_by_topic(n)) for n in names)
        if not client.spin_until(recorded, 60.0):
            missing = [n for n, _ in node.get_topic_names_and_types()
                       if node.get_publishers_info_by_topic(n) and not any(
                           ep.node_name == RECORDER.name
                           for ep in node.get_subscriptions_info_by_topic(n))]
            sys.exit("record_sample_bag: the recorder did not subscribe to "
                     + ", ".join(missing))
        t0 = time.monotonic()
        ticks = scripted_lift(client, spec, 10, 1e-3)
        client.spin_until(lambda: False, 0.5)     # the last messages reach the recorder
        print(f"recorded {ticks} ticks in {time.monotonic() - t0:.1f} s into {out}")
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
        procs.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
