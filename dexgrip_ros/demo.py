"""``make demo``: one closed-loop lift of an object the hand does not know, through the graph.

memory_node, sim_node (lockstep), afferent_node, estimator_node and controller_node
come up composed in this process on one EventsExecutor (dexgrip_ros/liftgraph.py);
the scene is reset to a 300 g suede block that vision does not recognise (material
"unknown": the controller starts from a low density guess and the friction it
estimates at the preload), and one ``Lift`` goal is sent to controller_node: grasp,
lift 2 cm, hold 2 s, replace, release. This process only scores the lift from the
simulator's truth (height, true slip, true mu) and prints a short summary: outcome,
lift-off time, peak grip, the hold's safety margin over the minimum grip, slips, the
friction the hand estimated against the truth, what memory holds afterwards. A
figure of forces, height, phases, slip estimate vs truth and spike rasters goes to
``out/demo_lift.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dexgrip_ros.errors import UserError

ROOT_OUT = Path("out")


def lift_demo(material: str, mass_kg: float, out_png: Path, controller: str,
              processes: bool = False) -> int:
    from dexgrip_interfaces.srv import GetLastObject

    from dexgrip_ros import topics
    from dexgrip_ros.control.api import LiftGoal
    from dexgrip_ros.control.cli import lift_json, lift_text
    from dexgrip_ros.control.plot import plot_lift
    from dexgrip_ros.control.suite import object_from_dict
    from dexgrip_ros.liftgraph import GraphOptions, LiftGraph

    obj = object_from_dict({"name": f"{material}_block", "material": material,
                            "mass_kg": mass_kg, "unknown": True,
                            "visual_id": f"{material}_block"})
    opts = GraphOptions(processes=processes, sensing=True, controller=controller)
    with LiftGraph(opts) as graph:
        nodes = ", ".join(n for n in ("memory_node", "sim_node", "afferent_node",
                                      "estimator_node", "controller_node")
                          if n != "estimator_node" or graph.require)
        print(f"{nodes} up and matched in {graph.startup_s:.1f} s "
              f"({'one process per node' if processes else 'composed, one executor'})")
        res = graph.lift(obj.spec, controller, LiftGoal(0.02, 2.0), seed=0, unknown=True)
        out = lift_json(res, obj.spec)
        print(lift_text(out, obj, controller))
        tr = res.trace
        height = (tr.object_z_m.max() - tr.object_z_m[0]) * 1e3 if tr is not None else 0.0
        sim_s = res.ticks * graph.opts.samples_per_tick * 1e-3
        print(f"  lift height {height:.1f} mm; weight measured in the hold "
              f"{res.report.estimated_weight_n:.3f} N (true {obj.spec.weight_n:.3f} N); "
              f"{res.ticks} lockstep ticks ({sim_s:.2f} s sim time) in {res.wall_s:.1f} s wall "
              f"(real-time factor {sim_s / max(res.wall_s, 1e-9):.2f})")
        client = graph.node.create_client(GetLastObject, topics.GET_LAST_OBJECT_SRV)
        try:
            got = graph.spinner.call(client, GetLastObject.Request(), 15.0, resend_s=2.0)
        finally:
            graph.node.destroy_client(client)
        if got.found:
            o = got.last_object
            print(f"  short-term memory holds {o.visual_id} ({o.material}), weight "
                  f"{o.weight_n:.3f} N, grip:load {o.force_ratio_thumb:.2f} / "
                  f"{o.force_ratio_finger:.2f}")
        else:
            print("  short-term memory holds nothing (the controller stored no last object)")
        plot_lift(res, obj.spec, out_png)
        print(f"figure: {out_png}")
    return 0 if out["released"] and not out["dropped"] else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dexgrip_ros.demo",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--material", default="suede",
                        help="material of the block (vision reports it as unknown)")
    parser.add_argument("--mass-kg", type=float, default=0.3, help="mass of the block")
    parser.add_argument("--controller", default="phase",
                        help="phase (ours, default) or a baseline: fixed_high, fixed_low")
    parser.add_argument("--processes", action="store_true", help="one process per node")
    parser.add_argument("--plot", type=Path, default=ROOT_OUT / "demo_lift.png",
                        help="where to write the figure (PNG)")
    args = parser.parse_args(argv)
    try:
        return lift_demo(args.material, args.mass_kg, args.plot, args.controller,
                         args.processes)
    except UserError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
