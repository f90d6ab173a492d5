"""The node graph as one process (one executor, several nodes) or as processes, same code.

Every dexgrip node class takes rclpy's Node keyword arguments (``context``,
``parameter_overrides``, ...) and spins on whatever executor it is added to, so
a graph is a list of :class:`NodeSpec` run either way:

* composed: :func:`compose` builds the nodes in one context and adds them to one
  :func:`~dexgrip_ros.nodeutil.make_executor` (rclpy's EventsExecutor), which the
  caller spins (a lockstep client, a controller); :func:`run_composed` is the
  Jazzy ``main()`` for such a process (``python -m dexgrip_ros.compose``).
  Messages still go through DDS (rclpy has no intra-process path), but one
  executor and no process switches make a lockstep tick 2-3x cheaper.
* processes: :class:`NodeProcesses` starts ``python -m <node module>`` for each
  spec with a params file of its parameters (the way a launcher would).

``python -m dexgrip_ros.compose [--nodes sim_node,afferent_node,memory_node]
[--ros-args --params-file graph.yaml]`` runs the graph composed; per-node
parameters go in the params file under each node's name (``-p`` would set
every node's parameter of that name).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from dexgrip_ros.errors import UserError
from dexgrip_ros.nodes import GRAPH, graph_entries


@dataclass(frozen=True)
class NodeSpec:
    """A node class of the package and the parameters it starts with."""

    cls: type
    parameters: Mapping[str, Any] = field(default_factory=dict)
    #: arguments before ``--ros-args`` when it runs as a process (``python -m module``)
    args: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        """The node's name (``NAME`` of its class)."""
        return self.cls.NAME

    @property
    def module(self) -> str:
        """The module whose ``main()`` runs the node as a process."""
        return self.cls.__module__

    def factory(self, **kwargs):
        """A no-argument callable making the node (``kwargs`` go to rclpy's Node)."""
        from rclpy.parameter import Parameter

        overrides = [Parameter(k, value=v) for k, v in self.parameters.items()]
        return partial(self.cls, parameter_overrides=overrides, **kwargs)


def private_domain() -> str:
    """Keep this process and the graph it starts off the network and other graphs.

    Unless the environment says otherwise: DDS discovery on this machine only and
    a random ROS domain in 51..101 (the tests claim 1..50; above 101 the DDS ports
    reach into Linux's ephemeral port range). Returns the domain id.
    """
    import random

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(51, 101)))
    return os.environ["ROS_DOMAIN_ID"]


#: Every graph node of the package by name (the one table, :mod:`dexgrip_ros.nodes`).
NODES = {e.name: e for e in GRAPH}


def node_classes(names=None) -> dict[str, type]:
    """The node classes called ``names`` (default: all), by node name."""
    return {e.name: e.load() for e in graph_entries(names)}


def lockstep_graph(samples_per_tick: int = 10, database: str | os.PathLike | None = None,
                   seed: int = 0) -> list[NodeSpec]:
    """The demo's graph: lockstep sim_node, afferent_node, memory_node (if ``database``)."""
    classes = node_classes()
    specs = [NodeSpec(classes["sim_node"], {"lockstep": True,
                                            "samples_per_tick": samples_per_tick,
                                            "seed": seed}),
             NodeSpec(classes["afferent_node"], {"seed": seed})]
    if database is not None:
        specs.append(NodeSpec(classes["memory_node"], {"database": str(database)}))
    return specs


class Composed:
    """Nodes built in one context and added to one executor (see :func:`compose`)."""

    def __init__(self, nodes: list, executor, context) -> None:
        self.nodes, self.executor, self.context = nodes, executor, context

    def node(self, name: str):
        """The node called ``name``."""
        return next(n for n in self.nodes if n.get_name() == name)

    def close(self) -> None:
        """Remove and destroy the nodes (in reverse order), shut the executor down."""
        for node in reversed(self.nodes):
            self.executor.remove_node(node)
            node.destroy_node()
        self.nodes = []
        self.executor.shutdown()


def compose(specs: Sequence[NodeSpec], context, executor=None) -> Composed:
    """Build ``specs`` in ``context`` and add them to ``executor`` (default: a new one).

    The caller initialised ``context`` and spins the executor; a node that cannot
    start raises UserError, and the nodes built before it are destroyed.
    """
    from dexgrip_ros.nodeutil import freeze_startup_objects, make_executor

    executor = make_executor(context) if executor is None else executor
    graph = Composed([], executor, context)
    try:
        for spec in specs:
            node = spec.factory(context=context)()
            graph.nodes.append(node)
            executor.add_node(node)
    except BaseException:
        graph.close()
        raise
    freeze_startup_objects()
    return graph


def run_composed(factories: Sequence, args: Sequence[str] | None = None) -> int:
    """``main()`` of one process running several nodes on one executor.

    ``factories`` are node classes or no-argument callables (``NodeSpec.factory()``);
    exit codes and one-line errors as :func:`dexgrip_ros.nodeutil.run_nodes`.
    """
    from dexgrip_ros.nodeutil import run_nodes

    return run_nodes([f.factory() if isinstance(f, NodeSpec) else f for f in factories], args)


# -- the same graph as processes -----------------------------------------------------

def _params_yaml(spec: NodeSpec) -> str:
    import yaml

    return yaml.safe_dump({spec.name: {"ros__parameters": dict(spec.parameters)}})


class NodeProcesses:
    """Each spec as ``python -m <module> --ros-args --params-file <its parameters>``.

    The processes are the launcher's (:class:`dexgrip_ros.launch.Child`): they die
    with this process, even if it is killed, and stop with SIGINT, then SIGTERM,
    then SIGKILL. Their output goes to ``log_dir/<node>.log`` when given, else
    nowhere.
    """

    def __init__(self, specs: Sequence[NodeSpec], log_level: str = "warn",
                 log_dir: Path | None = None) -> None:
        self._tmp = tempfile.TemporaryDirectory(prefix="dexgrip-graph-")
        self.dir = Path(self._tmp.name)
        self.log_dir = log_dir
        self.log_level = log_level
        self.children: list = []
        try:
            for spec in specs:
                self.start(spec)
        except BaseException:       # none of what did start may outlive the failure
            self.close()
            raise

    @property
    def procs(self) -> list[subprocess.Popen]:
        """The processes, in start order."""
        return [c.proc for c in self.children]

    def start(self, spec: NodeSpec):
        """Start (or restart) one node's process."""
        from dexgrip_ros.launch import Child
        from dexgrip_ros.nodes import NodeEntry

        params = self.dir / f"{spec.name}-{len(self.children)}.yaml"
        params.write_text(_params_yaml(spec))
        child = Child(NodeEntry(spec.name, spec.module, spec.cls.__name__),
                      [*spec.args, "--ros-args", "--params-file", str(params),
                       "--log-level", self.log_level],
                      dict(os.environ), out=lambda line: None, log_dir=self.log_dir)
        child.start()
        self.children.append(child)
        return child.proc

    def check_alive(self) -> None:
        """UserError naming every node process that has exited."""
        dead = [f"{c.name} (exit code {c.poll()})" for c in self.children if c.poll() is not None]
        if dead:
            raise UserError("node process exited: " + ", ".join(dead))

    def cpu_s(self) -> dict[str, float]:
        """CPU seconds (user + system) each node process has used so far, from /proc."""
        out = {}
        tick = os.sysconf("SC_CLK_TCK")
        for child in self.children:
            try:
                fields = Path(f"/proc/{child.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
                out[child.name] = (int(fields[11]) + int(fields[12])) / tick
            except (OSError, IndexError, ValueError):
                out[child.name] = float("nan")
        return out

    def stop(self, name: str | None = None, timeout: float = 10.0) -> None:
        """Stop the processes of node ``name`` (default: all)."""
        for child in self.children:
            if name in (None, child.name):
                child.stop(grace_s=timeout)

    def close(self) -> None:
        """Stop every process and remove the params files."""
        self.stop()
        self._tmp.cleanup()


def main(argv: list[str] | None = None) -> int:
    """``python -m dexgrip_ros.compose``: several nodes in one process."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    own = argv[:len(argv) - len(ros_args)]
    parser = argparse.ArgumentParser(prog="python -m dexgrip_ros.compose",
                                     description="Run several of the graph's nodes in this "
                                                 "process, on one executor.")
    parser.add_argument("--nodes", default="sim_node,afferent_node,memory_node",
                        help="comma-separated node names to run in this process "
                             f"(of {', '.join(NODES)}); parameters per node go in a "
                             "--ros-args --params-file")
    args = parser.parse_args(own)
    names = [n.strip() for n in args.nodes.split(",") if n.strip()]
    try:
        classes = node_classes(names or None) if names else {}
    except UserError as exc:
        parser.error(str(exc))
    if not classes:
        parser.error("--nodes names no node")
    return run_composed(list(classes.values()), [sys.argv[0], *ros_args])


if __name__ == "__main__":
    raise SystemExit(main())
