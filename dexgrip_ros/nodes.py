"""The package's nodes, in one table: the launcher, composition and ``ros2 launch`` read it.

Each entry names a node (its ROS name and console script), the module whose
``main()`` runs it as a process, and the ``Node`` subclass that composition puts
on a shared executor. :data:`GRAPH` is the graph in start order; the recorder
joins it only when recording. ``setup.py``'s console scripts are checked against
this table by the tests.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class NodeEntry:
    """One node: its ROS name, the module whose ``main()`` runs it, its class name."""

    name: str
    module: str
    cls: str

    def load(self) -> type:
        """The node class (imports its module)."""
        return getattr(importlib.import_module(self.module), self.cls)


#: The graph, in start order (memory first: the others may look things up in it).
GRAPH: tuple[NodeEntry, ...] = (
    NodeEntry("memory_node", "dexgrip_ros.memory_node", "MemoryNode"),
    NodeEntry("sim_node", "dexgrip_ros.sim_node", "SimNode"),
    NodeEntry("afferent_node", "dexgrip_ros.afferent_node", "AfferentNode"),
    NodeEntry("estimator_node", "dexgrip_ros.estimator_node", "EstimatorNode"),
    NodeEntry("controller_node", "dexgrip_ros.controller_node", "ControllerNode"),
)
RECORDER = NodeEntry("recorder_node", "dexgrip_ros.recorder_node", "RecorderNode")


def graph_entries(names: Iterable[str] | None = None) -> list[NodeEntry]:
    """The graph's entries called ``names`` (default: all), in start order."""
    if names is None:
        return list(GRAPH)
    wanted = list(names)
    known = [e.name for e in GRAPH]
    unknown = [n for n in wanted if n not in known]
    if unknown:
        from dexgrip_ros.errors import UserError

        raise UserError(f"unknown node(s) {', '.join(unknown)} (known: {', '.join(known)})")
    return [e for e in GRAPH if e.name in set(wanted)]
