"""The lockstep graph composed in one process and as processes: same code, same lift."""

import signal
import subprocess
import sys

from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray

from dexgrip_ros import topics
from dexgrip_ros.graph.bench import lift_once

TICKS = 120  # through lift-off into the hold (1.2 s of sim time)


def test_composed_and_processes_give_the_same_lift():
    composed = lift_once("composed", seed=3, ticks=TICKS)
    processes = lift_once("processes", seed=3, ticks=TICKS)
    assert composed["ticks"] == processes["ticks"] == TICKS
    a, b = composed["outcome"], processes["outcome"]
    assert a["lift_height_mm"] > 5.0, a            # the object left the table
    assert min(a["spikes"].values()) > 0, a         # every afferent class fired
    assert a["taxel_sum_n"]["thumb"]["normal_n"] > 100.0, a
    assert a == b                                   # bit for bit: lockstep, same seeds


def test_compose_entry_runs_nodes_in_one_process_and_stops_on_sigint(graph, tmp_path):
    # Free-running: sim_node's timer (steady clock) on the EventsExecutor drives the
    # ticks, afferent_node's subscription turns them into spikes, in one process.
    params = tmp_path / "graph.yaml"
    params.write_text("sim_node:\n  ros__parameters:\n    real_time_factor: 0.0\n"
                      "    rows: 3\n    cols: 19\n"
                      "afferent_node:\n  ros__parameters:\n    seed: 2\n")
    proc = graph.start("dexgrip_ros.compose", "--nodes", "sim_node,afferent_node",
                       "--ros-args", "--params-file", str(params))
    spikes, taxels = [], []
    graph.node.create_subscription(AfferentSpikes, topics.spikes("finger"), spikes.append,
                                   topics.STREAM_QOS)
    graph.node.create_subscription(TaxelArray, topics.taxels("finger"), taxels.append,
                                   topics.STREAM_QOS)
    assert graph.spin_until(lambda: len(spikes) >= 20, timeout=60), proc.output()
    assert (taxels[0].rows, taxels[0].cols) == (3, 19)       # the params file reached it
    assert proc.stop(signal.SIGINT) == 0, proc.output()
    assert "Traceback" not in proc.output()


def test_compose_entry_unknown_node_is_one_line_error():
    proc = subprocess.run([sys.executable, "-m", "dexgrip_ros.compose", "--nodes", "sim_node,x"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert "unknown node(s) x" in lines[-1], proc.stderr
    assert "Traceback" not in proc.stderr
