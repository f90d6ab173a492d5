"""Multi-process fixtures: node processes started with ``python -m``, always reaped."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from dexgrip_ros.nodeutil import Spinner

#: A FastDDS profile announcing a 1 s lease: a SIGKILLed participant then leaves every
#: peer's graph in about a second instead of 20 s (tests that kill nodes use it).
SHORT_LEASE_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="short_lease" is_default_profile="true">
    <rtps><builtin><discovery_config>
      <leaseDuration><sec>1</sec></leaseDuration>
      <leaseAnnouncement><nanosec>250000000</nanosec></leaseAnnouncement>
    </discovery_config></builtin></rtps>
  </participant>
</profiles>
"""


class NodeProcess:
    """One node in its own process; stderr/stdout go to a log file."""

    def __init__(self, module: str, args: list[str], log: Path) -> None:
        self.module, self.log = module, log
        self._out = open(log, "wb")  # noqa: SIM115
        self.proc = subprocess.Popen([sys.executable, "-m", module, *args],
                                     stdout=self._out, stderr=subprocess.STDOUT, env=os.environ)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._out.close()
        return self.proc.returncode

    def output(self) -> str:
        """The process's output so far (also after :meth:`stop`), with its exit code."""
        if not self._out.closed:
            self._out.flush()
        rc = self.proc.poll()
        return (self.log.read_text(errors="replace")
                + ("" if rc is None else f"\n[exit code {rc}]"))


class Graph(Spinner):
    """Starts node processes and gives the test its own rclpy node to talk to them."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.procs: list[NodeProcess] = []
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node("graph_test", context=self.context)
        super().__init__(SingleThreadedExecutor(context=self.context))
        self.executor.add_node(self.node)

    def start(self, module: str, *args: str) -> NodeProcess:
        proc = NodeProcess(module, list(args), self.tmp / f"{module}-{len(self.procs)}.log")
        self.procs.append(proc)
        return proc

    def call_once(self, client, request, timeout: float = 15.0):
        """Call a service exactly once (for requests that are not idempotent)."""
        return self.call(client, request, timeout, resend_s=None)

    def close(self) -> None:
        for proc in self.procs:
            proc.stop()
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def graph(tmp_path) -> Iterator[Graph]:
    g = Graph(tmp_path)
    try:
        yield g
    finally:
        g.close()
