"""`dexgrip launch --respawn` with the real nodes: a SIGKILLed node is reported, restarted, serves.

Specified outcome: the launcher prints ``<node> exited with code -9`` and
``restarted <node>``; the restarted memory_node answers a lookup with the
update acknowledged before the kill; SIGTERM to the launcher then stops every
node (the restarted one too) in order, exit code 0, no process left. The plain
start/SIGTERM case is test/graph/test_launch_graph.py.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading

import pytest
from dexgrip_interfaces.msg import MaterialRecord as MaterialRecordMsg
from dexgrip_interfaces.srv import LookupMaterial, UpdateMaterial

from dexgrip_ros.launch import STOP_ORDER
from dexgrip_ros.nodes import GRAPH


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.slow
def test_a_sigkilled_node_is_reported_restarted_and_serves_again(graph, short_lease, tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("sim_node:\n  ros__parameters:\n    lockstep: true\n"
                      "memory_node:\n  ros__parameters:\n"
                      f"    database: {tmp_path / 'mem.sqlite3'}\n")
    proc = subprocess.Popen([sys.executable, "-m", "dexgrip_ros.launch", "--params", str(params),
                             "--respawn", "--respawn-max", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=os.environ)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    text = lambda: "".join(lines)                                     # noqa: E731
    try:
        update = graph.node.create_client(UpdateMaterial, "memory/update_material")
        lookup = graph.node.create_client(LookupMaterial, "memory/lookup_material")
        res = graph.call_once(update, UpdateMaterial.Request(observed=MaterialRecordMsg(
            material="suede", friction=0.6, density_kg_m3=350.0, force_ratio=1.5)), 30.0)
        assert res.success, res.message
        pid = int(re.search(r"started memory_node \(pid (\d+)\)", text()).group(1))
        os.kill(pid, signal.SIGKILL)
        assert graph.spin_until(lambda: "restarted memory_node" in text(), 15), text()
        assert "[launch] memory_node exited with code -9" in text(), text()
        new_pid = int(re.search(r"restarted memory_node \(pid (\d+), restart 1 of 2\)",
                                text()).group(1))
        assert new_pid != pid and not _alive(pid)
        found = graph.call(lookup, LookupMaterial.Request(material="suede"), 30.0)
        assert found.found and found.record.lift_count == 1, found   # the restarted node serves
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(40)
        reader.join(5)
    out = text()
    assert proc.returncode == 0, out
    pids = [int(p) for p in re.findall(r"\[launch\] (?:re)?started \w+ \(pid (\d+)", out)]
    assert len(pids) == len(GRAPH) + 1, out
    assert not any(_alive(p) for p in pids), out
    stopped = re.findall(r"\[launch\] stopped (\w+) \(exit code (-?\d+)\)", out)
    # in STOP_ORDER (the controller, the sources of data, then the memory), all cleanly
    assert stopped == [(n, "0") for n in STOP_ORDER if n in {e.name for e in GRAPH}], out
    assert "Traceback" not in out, out


@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_a_stop_while_a_node_still_imports_is_a_clean_exit(tmp_path, monkeypatch, inherited):
    """A node stopped (SIGINT) during its module's imports exits 0 in silence (found under
    load: afferent_node stopped while numba compiled at import printed a KeyboardInterrupt
    traceback and exited -2), also when the launcher runs with SIGINT ignored (a background
    job of a script: SIG_IGN passes to the node through exec, and the SIGINT did nothing
    until the SIGTERM 10 s later, exit -15; seen in a fresh-clone CI run started with &)."""
    import time

    from dexgrip_ros.launch import Child
    from dexgrip_ros.nodes import NodeEntry

    (tmp_path / "slow_import_node.py").write_text(
        "import time\nprint('importing', flush=True)\ntime.sleep(30)\n")
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    lines: list[str] = []
    child = Child(NodeEntry("slow_node", "slow_import_node", "SlowNode"), [], env,
                  lines.append, None)
    before = signal.signal(signal.SIGINT, signal.SIG_IGN if inherited == "ignored" else
                           signal.default_int_handler)
    try:
        child.start()              # the child inherits SIGINT's disposition through exec
    finally:
        signal.signal(signal.SIGINT, before)
    deadline = time.monotonic() + 20.0
    while not lines and time.monotonic() < deadline:
        time.sleep(0.05)
    assert lines == ["[slow_node] importing"], lines
    assert child.stop(grace_s=10.0) == 0, lines
    assert not any("Traceback" in line or "KeyboardInterrupt" in line for line in lines), lines
