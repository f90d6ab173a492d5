"""Names and QoS of the graph's topics and services, in one place.

Every node takes its names from here so the graph agrees on them. Names are
relative (they resolve under a node's namespace), so a whole graph can be
pushed into a namespace (``--ros-args -r __ns:=/left_hand``).

QoS: tactile streams are *reliable* with a deep queue. In lockstep mode the
simulator waits for the controller, so a dropped sample would stall or skew
the loop; in free-running mode the depth bounds the latency instead.
Scene resets are latched (transient local) so late joiners still reset.

Ground truth (``sim/ground_truth/...``) is what the simulator knows and a real
hand does not. Only the recorder, dataset generation and scoring may subscribe
to it; an estimator or controller that did would be reading the answer.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from dexgrip_ros.core.constants import DIGITS  # noqa: F401  (re-exported for the nodes)


def taxels(digit: str) -> str:
    """TaxelArray stream of one digit."""
    return f"tactile/{digit}/taxels"


def spikes(digit: str) -> str:
    """AfferentSpikes stream of one digit."""
    return f"tactile/{digit}/spikes"


def wrench(digit: str) -> str:
    """Fingertip wrench (geometry_msgs/WrenchStamped) of one digit."""
    return f"fingertip/{digit}/wrench"


def slip_estimate(digit: str) -> str:
    """SlipEstimate stream of one digit (estimator_node, every tick)."""
    return f"estimation/{digit}/slip"


def friction_estimate(digit: str) -> str:
    """FrictionEstimate of one digit (estimator_node, once per grasp)."""
    return f"estimation/{digit}/friction"


GROUND_TRUTH_PREFIX = "sim/ground_truth"


def taxel_truth(digit: str) -> str:
    """TaxelGroundTruth of one digit (contact/slip flags, true contact forces).

    Ground truth: for the recorder, datasets and scoring only (:data:`GROUND_TRUTH_READERS`).
    """
    return f"{GROUND_TRUTH_PREFIX}/{digit}/taxels"


#: ObjectGroundTruth (pose, table contact, true mu per face, mass). Ground truth: for
#: the recorder, datasets and scoring only.
OBJECT_TRUTH = f"{GROUND_TRUTH_PREFIX}/object"
#: The nodes that may subscribe to ``sim/ground_truth/...`` besides scoring (the
#: demo's summary, test peers): the recorder, which also feeds dataset generation.
#: Estimators and controllers infer contact, slip, pose and friction from the
#: sensing topics instead; test/nodes/test_ground_truth_isolation.py lists the
#: graph's subscribers and fails on any other reader.
GROUND_TRUTH_READERS = ("recorder_node",)

GRASP_STATE = "controller/state"       # dexgrip_interfaces/GraspState, every tick
LIFT_ACTION = "controller/lift"        # dexgrip_interfaces/action/Lift
LOOKUP_MATERIAL_SRV = "memory/lookup_material"
UPDATE_MATERIAL_SRV = "memory/update_material"
GET_LAST_OBJECT_SRV = "memory/get_last_object"
SET_LAST_OBJECT_SRV = "memory/set_last_object"

PERCEPT = "vision/percept"             # dexgrip_interfaces/ObjectPercept
GRIP_COMMAND = "grip/command"          # dexgrip_interfaces/GripCommand
SCENE_RESET = "sim/scene_reset"        # std_msgs/Header: stamp = sim time of the reset
RESET_SCENE_SRV = "sim/reset_scene"    # dexgrip_interfaces/ResetScene

STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

# Readiness probe (dexgrip_ros.nodeutil.EndpointReporter, dexgrip_ros.lockstep): a
# std_msgs/Header on GRAPH_PROBE asks every graph node to answer on GRAPH_ENDPOINTS
# (diagnostic_msgs/DiagnosticArray) with what its endpoints have matched.
GRAPH_PROBE = "graph/probe"
GRAPH_ENDPOINTS = "graph/endpoints"
PROBE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
