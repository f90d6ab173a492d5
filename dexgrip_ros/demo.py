"""``make demo``: the deepest real slice of the graph that exists.

Now: a scripted lift through the node graph. ``sim_node`` (lockstep),
``afferent_node`` and ``memory_node`` run as separate processes; this process
plays the controller: for every control tick it answers the simulator with
the open-loop grip/load/arm profile of ``dexgrip_ros.sim.lift`` (the same
one the benchmark and the afferent experiments use), collects the taxel and
spike streams, and at the end stores what it measured (the object's weight in
the hold) in the short-term memory, then reads it back after restarting the
memory node. A figure of forces, height, slipping share and spike rasters is
written to ``out/demo_lift.png``.

The closed-loop controller and estimators replace the scripted profile when
they exist.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dexgrip_ros.errors import UserError

ROOT_OUT = Path("out")


def _proc(module: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", module, "--ros-args", *args,
                             "--log-level", "warn"])


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


class Controller:
    """The demo's ROS side: one node, its subscriptions, blocking helpers."""

    def __init__(self) -> None:
        import rclpy
        from dexgrip_interfaces.msg import (
            AfferentSpikes,
            GripCommand,
            ObjectGroundTruth,
            TaxelArray,
            TaxelGroundTruth,
        )
        from rclpy.executors import SingleThreadedExecutor

        from dexgrip_ros import topics
        from dexgrip_ros.nodeutil import Spinner

        self.rclpy, self.topics = rclpy, topics
        rclpy.init()
        self.node = rclpy.create_node("demo_controller")
        self.taxels = {d: [] for d in topics.DIGITS}
        self.spikes = {d: [] for d in topics.DIGITS}
        # ground truth, for scoring the lift (this process is the demo's scorer)
        self.taxel_truth = {d: [] for d in topics.DIGITS}
        self.object_truth: list = []
        self.subscriptions = []
        for d in topics.DIGITS:
            self.subscriptions += [
                self.node.create_subscription(TaxelArray, topics.taxels(d),
                                              self.taxels[d].append, topics.STREAM_QOS),
                self.node.create_subscription(AfferentSpikes, topics.spikes(d),
                                              self.spikes[d].append, topics.STREAM_QOS)]
        self.subscriptions += [self.node.create_subscription(
            TaxelGroundTruth, topics.taxel_truth(d), self.taxel_truth[d].append,
            topics.STREAM_QOS) for d in topics.DIGITS]
        self.subscriptions.append(self.node.create_subscription(
            ObjectGroundTruth, topics.OBJECT_TRUTH, self.object_truth.append,
            topics.STREAM_QOS))
        self.cmd = self.node.create_publisher(GripCommand, topics.GRIP_COMMAND,
                                              topics.COMMAND_QOS)
        self.GripCommand = GripCommand
        executor = SingleThreadedExecutor()
        executor.add_node(self.node)
        self.spinner = Spinner(executor)

    def spin_until(self, cond, timeout: float, what) -> None:
        """Spin until ``cond()``; else exit naming ``what``.

        ``what`` is a string, or a callable evaluated at the timeout (for messages
        that report the state then).
        """
        if not self.spinner.spin_until(cond, timeout):
            raise SystemExit(f"demo: timed out waiting for {what() if callable(what) else what}")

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
        self.spinner.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def run_lift(ctl: Controller, spec, samples_per_tick: int, dt: float) -> int:
    """Drive the lockstep simulator tick by tick with the scripted profile."""
    from dexgrip_ros.cliutil import progress
    from dexgrip_ros.control.scripted import T_END, lift_command
    from dexgrip_ros.msgconv import command_to_msg

    topics = ctl.topics
    # Every stream matched before the first tick: the streams are volatile, so a
    # sample published before its reader matches is gone (and the lockstep never
    # re-sends). Our own endpoints report matching; the afferent node's taxel
    # readers we can only see in the graph.
    ctl.spin_until(lambda: ctl.cmd.get_subscription_count() > 0
                   and all(s.get_publisher_count() > 0 for s in ctl.subscriptions)
                   and all(ctl.node.count_subscribers(topics.taxels(d)) >= 2
                           for d in topics.DIGITS),
                   30.0, "sim_node and afferent_node")
    t_end = time.monotonic() + 1.0
    ctl.spin_until(lambda: time.monotonic() > t_end, 2.0, "discovery")
    ticks = int(round(T_END / (samples_per_tick * dt)))
    for k in progress(range(ticks), total=ticks, desc="lift"):
        ctl.cmd.publish(command_to_msg(lift_command(k * samples_per_tick * dt, spec), k))
        # the next tick only once both digits' taxels *and spikes* are in, as a closed
        # loop would need them: the afferent node can then never fall more than one
        # message behind the simulator (a stall of 100 messages, the streams' history,
        # would lose samples for good)
        ctl.spin_until(lambda k=k: all(len(ctl.taxels[d]) > k and len(ctl.spikes[d]) > k
                                       for d in topics.DIGITS), 20.0,
                       lambda k=k: f"tick {k} (" + ", ".join(
                           f"{d} {len(ctl.taxels[d])} taxel / {len(ctl.spikes[d])} spike"
                           for d in topics.DIGITS) + " messages)")
    return ticks


def summarise(ctl: Controller, spec, out_png: Path) -> dict:
    """Stack the streams, measure the lift, draw the figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dexgrip_ros.afferents.params import CLASS_NAMES
    from dexgrip_ros.control.scripted import T_HOLD, T_REPLACE
    from dexgrip_ros.msgconv import (
        object_truth_from_msg,
        spikes_from_msg,
        taxel_truth_from_msg,
        taxels_from_msg,
    )

    # the ground truth of the last tick was published after its taxels: wait for it
    ticks = len(ctl.taxels["finger"])
    ctl.spin_until(lambda: len(ctl.object_truth) >= ticks
                   and all(len(ctl.taxel_truth[d]) >= ticks for d in ctl.taxel_truth),
                   10.0, "the simulator's ground truth")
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
    counts = np.zeros(4, int)
    for d in ctl.spikes:
        for _, units, block in map(spikes_from_msg, ctl.spikes[d]):
            np.add.at(counts, units.unit_class[block.unit_index], 1)
    return {"lift_height_mm": float((z.max() - z[0]) * 1e3), "weight_n": weight,
            "max_slip_share": float(max(share[d].max() for d in share)),
            "spikes": {CLASS_NAMES[c]: int(counts[c]) for c in CLASS_NAMES}}


def lift_demo(material: str, mass_kg: float, out_png: Path) -> int:
    from dexgrip_interfaces.msg import LastObject
    from dexgrip_interfaces.srv import GetLastObject, ResetScene, SetLastObject

    from dexgrip_ros.core.materials import load_materials
    from dexgrip_ros.core.objects import DEFAULT_SIZE_M, ObjectSpec
    from dexgrip_ros.msgconv import spec_to_msg

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(101, 200)))
    # The spec this process scripts the lift for, and the request the simulator gets
    # (msgconv's spec_to_msg, which the simulator's spec_from_msg turns back into it).
    try:
        materials = load_materials()
        spec = ObjectSpec.from_dict({"material": material, "mass_kg": mass_kg,
                                     "visual_id": f"{material}_block",
                                     "size_m": DEFAULT_SIZE_M}, materials)
        req = ResetScene.Request(seed=0, spec=spec_to_msg(spec, materials))
    except UserError as exc:
        raise SystemExit(f"demo: {exc}") from None
    n, dt = 10, 1e-3
    with tempfile.TemporaryDirectory(prefix="dexgrip-demo-") as tmp:
        db = Path(tmp) / "memory.sqlite3"
        procs = [_proc("dexgrip_ros.sim_node", "-p", "lockstep:=true",
                       "-p", f"samples_per_tick:={n}"),
                 _proc("dexgrip_ros.afferent_node"),
                 _proc("dexgrip_ros.memory_node", "-p", f"database:={db}")]
        ctl = Controller()
        try:
            res = ctl.call(ResetScene, ctl.topics.RESET_SCENE_SRV, req)
            if not res.success:
                raise SystemExit(f"demo: reset_scene failed: {res.message}")
            print(f"sim_node, afferent_node, memory_node up (ROS_DOMAIN_ID "
                  f"{os.environ['ROS_DOMAIN_ID']}); {res.message}")
            t0 = time.monotonic()
            ticks = run_lift(ctl, spec, n, dt)
            wall = time.monotonic() - t0
            result = summarise(ctl, spec, out_png)
            print(f"lifted through {ticks} lockstep ticks ({ticks * n * dt:.2f} s sim time) "
                  f"in {wall:.1f} s wall")
            print(f"lift height {result['lift_height_mm']:.1f} mm, weight measured in the hold "
                  f"{result['weight_n']:.3f} N (true {spec.weight_n:.3f} N), peak slipping "
                  f"share {result['max_slip_share']:.2f}")
            print("afferent spikes (both digits): " + ", ".join(
                f"{k} {v}" for k, v in result["spikes"].items()))
            last = LastObject(visual_id=spec.visual_id, material=material,
                              force_ratio_thumb=1.0, force_ratio_finger=1.0,
                              weight_n=result["weight_n"])
            last.force_ratio_thumb = last.force_ratio_finger = 1.6 / spec.material.mu_static
            ok = ctl.call(SetLastObject, "memory/set_last_object",
                          SetLastObject.Request(last_object=last))
            if not ok.success:
                raise SystemExit(f"demo: memory rejected the lift: {ok.message}")
            _stop(procs[0])  # the lift is over: no more ticks
            _stop(procs[2])
            procs[2] = _proc("dexgrip_ros.memory_node", "-p", f"database:={db}")
            got = ctl.call(GetLastObject, "memory/get_last_object", GetLastObject.Request())
            print(f"memory_node restarted; short-term memory holds {got.last_object.visual_id}, "
                  f"weight {got.last_object.weight_n:.3f} N")
            print(f"figure: {out_png}")
        finally:
            ctl.close()
            for p in procs:
                _stop(p)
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
