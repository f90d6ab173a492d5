"""The lockstep graph composed in one process and as processes: same code, same lift."""

import signal
import subprocess
import sys
import time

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


def test_compose_entry_runs_nodes_in_one_process_and_stops_on_sigint(tmp_path):
    params = tmp_path / "graph.yaml"
    params.write_text("sim_node:\n  ros__parameters:\n    lockstep: true\n"
                      "afferent_node:\n  ros__parameters:\n    seed: 2\n")
    proc = subprocess.Popen([sys.executable, "-m", "dexgrip_ros.compose", "--nodes",
                             "sim_node,afferent_node", "--ros-args", "--params-file", str(params)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60
        lines = []
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if "afferent model ready" in line or not line:
                break
        assert any("[sim_node]: lockstep at" in ln for ln in lines), "".join(lines)
        assert any("[afferent_node]" in ln for ln in lines), "".join(lines)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, "".join(lines) + out
    assert "Traceback" not in out


def test_compose_entry_unknown_node_is_one_line_error():
    proc = subprocess.run([sys.executable, "-m", "dexgrip_ros.compose", "--nodes", "sim_node,x"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert "unknown node(s) x" in lines[-1], proc.stderr
    assert "Traceback" not in proc.stderr
