"""Fault tier: node processes killed, stopped, starved of disk or of messages mid-lift.

Every fault here has a specified outcome that the test checks (the client's
timeout names the stalled node, a resumed lift loses and repeats no tick, no
acknowledged update is lost, a bag stays readable). The cases marked ``slow``
run under ``make faults`` (``DEXGRIP_FAULTS_ALL=1``); ``make test`` runs the
others. The multi-process harness (``graph`` fixture) is the graph tier's own.
"""

from __future__ import annotations

import importlib.util
import os
import signal
from dataclasses import dataclass
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "dexgrip_test_graph_conftest", Path(__file__).resolve().parents[1] / "graph" / "conftest.py")
_graph = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_graph)
graph = _graph.graph          # the same multi-process harness as test/graph
Graph = _graph.Graph

SEED = 3
#: A killed participant stays in every peer's graph until its DDS lease runs out
#: (20 s by default), where "is my reader matched" checks would count it: the
#: node processes of this tier announce a 1 s lease.
SHORT_LEASE_PROFILE = _graph.SHORT_LEASE_PROFILE
SIM_ARGS = ("--ros-args", "-p", "lockstep:=true", "-p", "rows:=3", "-p", "cols:=19",
            "-p", "object.material:=plastic", "-p", f"seed:={SEED}")
AFFERENT_ARGS = ("--ros-args", "-p", f"seed:={SEED}")


def pytest_collection_modifyitems(config, items):
    if os.environ.get("DEXGRIP_FAULTS_ALL"):
        return
    skip = pytest.mark.skip(reason="slow fault case: run by make faults (DEXGRIP_FAULTS_ALL=1)")
    for item in items:
        if "slow" in item.keywords and "test/faults/" in str(item.fspath).replace(os.sep, "/"):
            item.add_marker(skip)


@pytest.fixture
def short_lease(tmp_path, monkeypatch) -> None:
    """Processes started from now on announce a 1 s DDS lease."""
    profile = tmp_path / "short_lease.xml"
    profile.write_text(SHORT_LEASE_PROFILE)
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(profile))


@dataclass
class Lift:
    """A lockstep sim_node + afferent_node as processes, driven by this test's client."""

    graph: object
    client: object
    sim: object
    afferent: object
    spec: object

    def command(self, k: int):
        from dexgrip_ros.control.scripted import lift_command

        return lift_command(k * 0.01, self.spec)   # 10 samples of 1 ms per tick

    def run(self, ticks: int, timeout: float = 20.0) -> None:
        """Step on from the client's tick to ``ticks``."""
        while self.client.tick < ticks:
            self.client.step(self.command(self.client.tick), timeout=timeout)

    def ticks(self) -> dict[str, list[int]]:
        """The tick of every message each stream delivered, in arrival order."""
        return {name: [tick_of(m) for m in msgs] for name, msgs in self.client.received.items()}

    def wait_gone(self, name: str, timeout: float = 15.0) -> bool:
        """Wait until node ``name`` has left the graph (its lease ran out)."""
        return self.graph.spin_until(lambda: name not in self.graph.node.get_node_names(),
                                     timeout)


def tick_of(msg) -> int:
    """The tick of a stream message: its ``tick``, or (spikes) its start over its duration."""
    from dexgrip_ros.msgconv import seconds

    if hasattr(msg, "tick"):
        return int(msg.tick)
    return int(round(seconds(msg.header.stamp) / (msg.num_bins * msg.bin_width_s)))


def start_lift(g, afferent_args=AFFERENT_ARGS, client=None) -> Lift:
    """Start sim_node and afferent_node, wait until ``client()`` (default: a LockstepClient
    on the harness's node) sees them ready."""
    from dexgrip_ros.core.materials import load_materials
    from dexgrip_ros.core.objects import ObjectSpec
    from dexgrip_ros.lockstep import LockstepClient

    sim = g.start("dexgrip_ros.sim_node", *SIM_ARGS)
    afferent = g.start("dexgrip_ros.afferent_node", *afferent_args)
    client = LockstepClient(g.node, g.executor) if client is None else client()
    client.wait_ready(timeout=60)
    spec = ObjectSpec.from_dict({"material": "plastic"}, load_materials())
    return Lift(g, client, sim, afferent, spec)


@pytest.fixture
def lift(graph, short_lease) -> Lift:
    """A ready lockstep lift (no tick run yet); its nodes announce a 1 s lease."""
    return start_lift(graph)


@pytest.fixture
def lift_default_lease(graph) -> Lift:
    """A ready lockstep lift whose nodes keep DDS's default 20 s lease.

    A process stopped for longer than its lease is dropped by its peers, and the
    volatile messages sent to it meanwhile are gone: a SIGSTOP within the lease
    loses nothing.
    """
    return start_lift(graph)


def send(proc, sig: int) -> None:
    """Signal a NodeProcess (SIGCONT first if it is being killed while stopped)."""
    proc.proc.send_signal(sig)
    if sig == signal.SIGKILL:
        proc.proc.wait(10)
