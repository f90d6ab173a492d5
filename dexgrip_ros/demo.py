"""``make demo``: the deepest real slice of the graph that exists.

Now: a scripted lift through the node graph. ``sim_node`` (lockstep),
``afferent_node`` and ``memory_node`` run as separate processes; this process
plays the controller through the lockstep client (``dexgrip_ros.lockstep``):
for every control tick it answers the simulator with the open-loop
grip/load/arm profile of ``dexgrip_ros.control.scripted`` (the same one the
benchmarks and the afferent experiments use), collects the taxel and spike
streams, reports the ticks' wall time (median, p99; start-up apart), and at
the end stores what it measured (the object's weight in the hold) in the
short-term memory, then reads it back after restarting the
memory node. A figure of forces, height, slipping share and spike rasters is
written to ``out/demo_lift.png``.

The closed-loop controller and estimators replace the scripted profile when
they exist.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from dexgrip_ros.errors import UserError

ROOT_OUT = Path("out")


class Controller:
    """The demo's ROS side: one node, the lockstep client on it, blocking helpers.

    ``taxels``, ``spikes``, ``taxel_truth`` (per digit) and ``object_truth`` are the
    client's streams.
    """

    def __init__(self) -> None:
        import rclpy

        from dexgrip_ros import topics
        from dexgrip_ros.lockstep import (
            OBJECT_TRUTH_STREAM,
            LockstepClient,
            default_streams,
            spike_stream,
            taxel_stream,
            taxel_truth_stream,
            truth_streams,
        )
        from dexgrip_ros.nodeutil import make_executor

        self.rclpy, self.topics = rclpy, topics
        rclpy.init()
        self.node = rclpy.create_node("demo_controller")
        executor = make_executor()
        executor.add_node(self.node)
        # this process is the demo's scorer too: it also collects the ground truth
        self.lockstep = LockstepClient(self.node, executor,
                                       streams=default_streams() + truth_streams())
        self.spinner = self.lockstep
        received = self.lockstep.received
        self.taxels = {d: received[taxel_stream(d)] for d in topics.DIGITS}
        self.spikes = {d: received[spike_stream(d)] for d in topics.DIGITS}
        self.taxel_truth = {d: received[taxel_truth_stream(d)] for d in topics.DIGITS}
        self.object_truth = received[OBJECT_TRUTH_STREAM]

    def call(self, srv_type, name: str, request, timeout: float = 30.0):
        """Call a service; the demo's requests are idempotent, so they may be re-sent."""
        client = self.node.create_client(srv_type, name)
        try:
            return self.spinner.call(client, request, timeout, resend_s=2.0)
        except UserError as exc:
            raise SystemExit(f"demo: {exc}") from None
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self.spinner.executor.remove_node(self.node)
        self.node.destroy_node()
        self.spinner.executor.shutdown()
        self.rclpy.try_shutdown()


def run_lift(ctl: Controller, spec, samples_per_tick: int, dt: float) -> int:
    """Drive the lockstep simulator tick by tick with the scripted profile.

    The lockstep client sends tick 0 only once sim_node and afferent_node have
    matched each other and this node both ways, and each next tick once both
    digits' taxels *and spikes* of the last one are in, as a closed loop would need
    them: the afferent node can then never fall behind the simulator.
    """
    from dexgrip_ros.lockstep import scripted_lift

    try:
        return scripted_lift(ctl.lockstep, spec, samples_per_tick, dt)
    except UserError as exc:
        raise SystemExit(f"demo: {exc}") from None


def summarise(ctl: Controller, spec, out_png: Path) -> dict:
    """Stack the streams, measure the lift, draw the figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dexgrip_ros.afferents.params import CLASS_NAMES
    from dexgrip_ros.control.scripted import T_HOLD, T_REPLACE
    from dexgrip_ros.lockstep import lift_outcome
    from dexgrip_ros.msgconv import (
        object_truth_from_msg,
        spikes_from_msg,
        taxel_truth_from_msg,
        taxels_from_msg,
    )

    # every stream, ground truth included, has its message of every tick (the client
    # waited for them before each next tick)
    taxels = {d: [taxels_from_msg(m) for m in ctl.taxels[d]] for d in ctl.taxels}
    truth = {d: [taxel_truth_from_msg(m) for m in ctl.taxel_truth[d]] for d in ctl.taxel_truth}
    objects = [object_truth_from_msg(m) for m in ctl.object_truth]
    first = taxels["finger"][0]
    n, dt = first.samples, first.sample_period_s
    t = np.arange(len(taxels["finger"]) * n) * dt + dt
    normal = {d: np.concatenate([b.normal_n.sum(axis=(1, 2)) for b in taxels[d]])
              for d in taxels}
    # Tangential force of each pad (the load it carries): magnitude of the summed shear.
    tangential = {d: np.concatenate([np.hypot(b.shear_x_n.sum(axis=(1, 2)),
                                              b.shear_y_n.sum(axis=(1, 2))) for b in taxels[d]])
                  for d in taxels}
    # slipping share of the contact: ground truth (scoring may read it, a controller not)
    share = {d: np.concatenate([b.slip_share for b in truth[d]]) for d in truth}
    tick_t = np.array([o.stamp for o in objects])
    z = np.array([o.pose.position[2] for o in objects])
    hold = (t > T_HOLD + 0.1) & (t < T_REPLACE)
    load_total = tangential["thumb"] + tangential["finger"]
    weight = float(np.median(load_total[hold])) if hold.any() else float("nan")
    # the grip:load ratio each digit held with, from its own taxels (what memory keeps)
    ratio = {d: float(np.median(normal[d][hold] / np.maximum(tangential[d][hold], 1e-6)))
             if hold.any() else float("nan") for d in taxels}

    fig, ax = plt.subplots(5, 1, figsize=(9, 10), sharex=True,
                           gridspec_kw={"height_ratios": [1.2, 1.2, 0.8, 0.8, 2.0]})
    for d in ctl.taxels:
        ax[0].plot(t, normal[d], lw=1, label=f"{d} grip (taxel sum)")
        ax[1].plot(t, tangential[d], lw=1, label=f"{d} load (taxel sum)")
        ax[3].plot(t, share[d], lw=1, label=d)
    ax[0].set_ylabel("grip force (N)")
    ax[1].axhline(spec.weight_n / 2, color="0.6", ls=":", lw=1, label="half the weight")
    ax[1].set_ylabel("load force (N)")
    ax[2].plot(tick_t, (z - z[0]) * 1e3, "k", lw=1)
    ax[2].set_ylabel("height (mm)")
    ax[3].set_ylabel("slipping\nshare")
    colors = ["tab:red", "tab:blue", "tab:orange", "tab:green"]
    finger = [spikes_from_msg(m) for m in ctl.spikes["finger"]]
    classes = finger[0][1].unit_class
    order = np.argsort(classes, kind="stable")
    row_of = np.empty_like(order)
    row_of[order] = np.arange(order.size)
    for _, _, block in finger:
        u = block.unit_index
        ax[4].scatter(block.times(), row_of[u], s=1.5, c=[colors[c] for c in classes[u]],
                      marker="|")
    for code, name in CLASS_NAMES.items():
        rows = row_of[classes == code]
        if rows.size:
            ax[4].text(t[-1], rows.mean(), f" {name}", color=colors[code], va="center",
                       fontsize=8)
    ax[4].set_ylabel("finger afferent units")
    ax[4].set_xlabel("sim time (s)")
    for a in (ax[0], ax[1], ax[3]):
        a.legend(fontsize=7, loc="upper left")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"Scripted lift through the ROS graph: {spec.visual_id} ({spec.material.name}, "
                 f"{spec.mass * 1e3:.0f} g)", fontsize=10)
    fig.tight_layout()
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=100)
    plt.close(fig)
    outcome = lift_outcome(ctl.lockstep.received)
    return {"lift_height_mm": outcome["lift_height_mm"], "weight_n": weight,
            "force_ratio": ratio, "max_slip_share": float(max(share[d].max() for d in share)),
            "spikes": outcome["spikes"]}


def lift_demo(material: str, mass_kg: float, out_png: Path) -> int:
    from dexgrip_interfaces.msg import LastObject
    from dexgrip_interfaces.srv import GetLastObject, ResetScene, SetLastObject

    from dexgrip_ros.compose import (
        NodeProcesses,
        NodeSpec,
        lockstep_graph,
        node_classes,
        private_domain,
    )
    from dexgrip_ros.lockstep import scene_request, tick_summary
    from dexgrip_ros.nodeutil import freeze_startup_objects

    domain = private_domain()
    # The spec this process scripts the lift for and the request the simulator gets
    # are one (lockstep.scene_request, through msgconv).
    try:
        req, spec = scene_request(material, mass_kg, seed=0)
    except UserError as exc:
        raise SystemExit(f"demo: {exc}") from None
    n, dt = 10, 1e-3
    with tempfile.TemporaryDirectory(prefix="dexgrip-demo-") as tmp:
        db = Path(tmp) / "memory.sqlite3"
        t_start = time.monotonic()
        procs = NodeProcesses(lockstep_graph(samples_per_tick=n, database=db))
        ctl = Controller()
        try:
            res = ctl.call(ResetScene, ctl.topics.RESET_SCENE_SRV, req)
            if not res.success:
                raise SystemExit(f"demo: reset_scene failed: {res.message}")
            try:
                ctl.lockstep.wait_ready()
            except UserError as exc:
                raise SystemExit(f"demo: {exc}") from None
            startup = time.monotonic() - t_start
            print(f"sim_node, afferent_node, memory_node up and matched in {startup:.1f} s "
                  f"(ROS_DOMAIN_ID {domain}); {res.message}")
            freeze_startup_objects()
            t0 = time.monotonic()
            ticks = run_lift(ctl, spec, n, dt)
            wall = time.monotonic() - t0
            procs.stop("sim_node")  # the lift is over: no more ticks (nor waiting for them)
            result = summarise(ctl, spec, out_png)
            st = tick_summary(ctl.lockstep.tick_s)
            print(f"lifted through {ticks} lockstep ticks ({ticks * n * dt:.2f} s sim time) "
                  f"in {wall:.1f} s wall: per tick median {st['median']:.1f} ms, "
                  f"p99 {st['p99']:.1f} ms, max {st['max']:.1f} ms "
                  f"(real-time factor {ticks * n * dt / sum(ctl.lockstep.tick_s):.2f})")
            print(f"lift height {result['lift_height_mm']:.1f} mm, weight measured in the hold "
                  f"{result['weight_n']:.3f} N (true {spec.weight_n:.3f} N), peak slipping "
                  f"share {result['max_slip_share']:.2f}")
            print("afferent spikes (both digits): " + ", ".join(
                f"{k} {v}" for k, v in result["spikes"].items()))
            # what the lift measured (taxel forces), not the simulator's mu
            last = LastObject(visual_id=spec.visual_id, material=material,
                              force_ratio_thumb=result["force_ratio"]["thumb"],
                              force_ratio_finger=result["force_ratio"]["finger"],
                              weight_n=result["weight_n"])
            ok = ctl.call(SetLastObject, "memory/set_last_object",
                          SetLastObject.Request(last_object=last))
            if not ok.success:
                raise SystemExit(f"demo: memory rejected the lift: {ok.message}")
            procs.stop("memory_node")
            procs.start(NodeSpec(node_classes()["memory_node"], {"database": str(db)}))
            got = ctl.call(GetLastObject, "memory/get_last_object", GetLastObject.Request())
            if not got.found:
                raise SystemExit("demo: the restarted memory_node holds no last object")
            print(f"memory_node restarted; short-term memory holds {got.last_object.visual_id}, "
                  f"weight {got.last_object.weight_n:.3f} N, grip:load "
                  f"{got.last_object.force_ratio_thumb:.2f} / "
                  f"{got.last_object.force_ratio_finger:.2f}")
            print(f"figure: {out_png}")
        finally:
            ctl.close()
            procs.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dexgrip_ros.demo",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--material", default="wood", help="material of the lifted block")
    parser.add_argument("--mass-kg", type=float, default=0.2, help="mass of the block")
    parser.add_argument("--plot", type=Path, default=ROOT_OUT / "demo_lift.png",
                        help="where to write the figure (PNG)")
    args = parser.parse_args(argv)
    return lift_demo(args.material, args.mass_kg, args.plot)


if __name__ == "__main__":
    raise SystemExit(main())
