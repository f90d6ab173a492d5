"""`dexgrip launch` brings up the real graph and takes it down without orphans."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from dexgrip_ros.nodes import GRAPH


def lockstep_params(tmp_path: Path) -> Path:
    """A parameters file: sim_node in lockstep, the memory in ``tmp_path``."""
    params = tmp_path / "params.yaml"
    params.write_text("sim_node:\n  ros__parameters:\n    lockstep: true\n"
                      "memory_node:\n  ros__parameters:\n"
                      f"    database: {tmp_path / 'mem.sqlite3'}\n")
    return params


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("composed", [False, True], ids=["processes", "composed"])
def test_launch_starts_every_node_and_sigterm_leaves_no_orphan(graph, tmp_path, composed):
    params = lockstep_params(tmp_path)
    proc = subprocess.Popen([sys.executable, "-m", "dexgrip_ros.launch", "--params", str(params),
                             "--log-dir", str(tmp_path / "logs")]
                            + (["--composed"] if composed else []),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=os.environ)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        names = {e.name for e in GRAPH}
        assert graph.spin_until(lambda: names <= set(graph.node.get_node_names()), 30.0), \
            graph.node.get_node_names()
        # the nodes run with the file's parameters: sim_node is in lockstep
        source = "[graph]" if composed else "[sim_node]"
        assert graph.spin_until(lambda: any(source in x and "lockstep" in x
                                            for x in lines), 10.0), "".join(lines)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(40)
        reader.join(5)
    out = "".join(lines)
    assert proc.returncode == 0, out
    pids = [int(p) for p in re.findall(r"\[launch\] started \w+ \(pid (\d+)\)", out)]
    assert len(pids) == (1 if composed else len(GRAPH)), out
    assert not any(_alive(p) for p in pids)
    stopped = re.findall(r"\[launch\] stopped (\w+) \(exit code (-?\d+)\)", out)
    assert [n for n, _ in stopped] == (["graph"] if composed else
                                       ["controller_node", "sim_node", "afferent_node",
                                        "estimator_node", "memory_node"]), out
    assert all(code == "0" for _, code in stopped), out
    assert (tmp_path / "logs" / f"{'graph' if composed else 'sim_node'}.log").read_text().strip()


def test_a_lift_through_the_launcher_is_recorded_and_the_bag_is_complete(graph, tmp_path):
    """The issue-11 check: launch with --record, lift, SIGTERM: no orphans, a complete bag."""
    import json

    from dexgrip_ros.control.scripted import lift_command
    from dexgrip_ros.lockstep import (
        OBJECT_TRUTH_STREAM,
        LockstepClient,
        default_streams,
        scene_request,
        truth_streams,
    )

    ticks = 100                               # to 1.0 s: lift-off and 30 mm of rise
    params = lockstep_params(tmp_path)
    bag = tmp_path / "lift_bag"
    proc = subprocess.Popen([sys.executable, "-m", "dexgrip_ros.launch", "--params", str(params),
                             "--record", str(bag)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=os.environ)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        client = LockstepClient(graph.node, graph.executor,
                                streams=default_streams() + truth_streams())
        req, spec = scene_request("wood")
        assert client.reset_scene(req).success
        client.wait_ready(timeout=60)
        # the recorder subscribes to what it discovers: wait until it has every stream
        # the test counts (the spikes appear later than the taxels)
        counted = [f"/tactile/{d}/{k}" for d in ("thumb", "finger")
                   for k in ("taxels", "spikes")] + ["/grip/command"]
        assert graph.spin_until(lambda: all(
            any(ep.node_name == "recorder_node"
                for ep in graph.node.get_subscriptions_info_by_topic(t)) for t in counted),
            30.0)
        graph.spin_until(lambda: False, 1.0)      # and its matching settles
        for k in range(ticks):
            client.step(lift_command(k * 0.01, spec))
        z = [m.pose.position.z for m in client.received[OBJECT_TRUTH_STREAM]]
        assert max(z) - z[0] > 0.005, "the object was lifted"
        graph.spin_until(lambda: False, 0.5)      # the last messages reach the recorder
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(60)
        reader.join(5)
    out = "".join(lines)
    assert proc.returncode == 0, out
    stopped = re.findall(r"\[launch\] stopped (\w+) \(exit code (-?\d+)\)", out)
    assert stopped[-1] == ("recorder_node", "0"), out          # the recorder last
    pids = [int(p) for p in re.findall(r"\[launch\] started \w+ \(pid (\d+)\)", out)]
    assert not any(_alive(p) for p in pids)
    info = subprocess.run([sys.executable, "-m", "dexgrip_ros.cli", "bag", "info", str(bag),
                           "--json"], capture_output=True, text=True, timeout=60)
    assert info.returncode == 0, info.stderr                   # complete: no repair needed
    counts = {t["name"]: t["count"] for t in json.loads(info.stdout)["topics"]}
    for d in ("thumb", "finger"):
        assert counts[f"/tactile/{d}/taxels"] == ticks and counts[f"/tactile/{d}/spikes"] == ticks
    assert counts["/grip/command"] == ticks
