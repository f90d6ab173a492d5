"""No node outside the recorder and scoring reads the simulator's ground truth.

Brings up every node of the graph (nodes.GRAPH: memory, sim, afferents, estimator,
controller) and a scorer, lists the
graph's topics with their types and each ground-truth topic's subscribers.
"""

from dexgrip_interfaces.msg import ObjectGroundTruth, TaxelGroundTruth
from rclpy.node import Node
from rclpy.parameter import Parameter

from dexgrip_ros import topics
from dexgrip_ros.afferent_node import AfferentNode
from dexgrip_ros.controller_node import ControllerNode
from dexgrip_ros.estimator_node import EstimatorNode
from dexgrip_ros.memory_node import MemoryNode
from dexgrip_ros.nodes import GRAPH
from dexgrip_ros.sim_node import SimNode

SCORER = "scorer"   # this test's peer: scoring may read ground truth
ALLOWED = set(topics.GROUND_TRUTH_READERS) | {SCORER}
TRUTH_TYPES = {"dexgrip_interfaces/msg/TaxelGroundTruth",
               "dexgrip_interfaces/msg/ObjectGroundTruth"}


def test_only_recorder_and_scoring_subscribe_to_ground_truth(ros, tmp_path):
    c = ros.context
    ros.add(SimNode(context=c, parameter_overrides=[
        Parameter("lockstep", value=True), Parameter("rows", value=3),
        Parameter("cols", value=19)]))
    ros.add(AfferentNode(context=c))
    ros.add(MemoryNode(context=c, parameter_overrides=[
        Parameter("database", value=str(tmp_path / "memory.sqlite3"))]))
    ros.add(EstimatorNode(context=c))
    ros.add(ControllerNode(context=c))
    # every node of the graph is in this test: a new one must be added here too
    assert {n.get_name() for n in ros.nodes} >= {e.name for e in GRAPH}
    scorer = ros.add(Node(SCORER, context=c))
    scorer.create_subscription(ObjectGroundTruth, topics.OBJECT_TRUTH, lambda _: None,
                               topics.STREAM_QOS)
    scorer.create_subscription(TaxelGroundTruth, topics.taxel_truth("thumb"), lambda _: None,
                               topics.STREAM_QOS)
    truth_topics = {"/" + topics.OBJECT_TRUTH} | {"/" + topics.taxel_truth(d)
                                                  for d in topics.DIGITS}

    def readers(topic: str) -> set[str]:
        return {i.node_name for i in scorer.get_subscriptions_info_by_topic(topic)}

    def graph_up() -> bool:
        names = {t for t, _ in scorer.get_topic_names_and_types()}
        return (truth_topics <= names and SCORER in readers("/" + topics.OBJECT_TRUTH)
                and all({"afferent_node", "estimator_node", "controller_node"}
                        <= readers("/" + topics.taxels(d)) for d in topics.DIGITS))

    assert ros.spin_until(graph_up, timeout=20), scorer.get_topic_names_and_types()
    listing = scorer.get_topic_names_and_types()
    # the listing sees subscribers at all: the afferent node reads the sensing topics
    assert readers("/" + topics.taxels("finger")) >= {"afferent_node"}
    checked = set()
    for topic, types in listing:
        if topic.startswith("/" + topics.GROUND_TRUTH_PREFIX + "/"):
            assert set(types) <= TRUTH_TYPES, (topic, types)
            bad = readers(topic) - ALLOWED
            assert not bad, f"{topic} is read by {sorted(bad)}: ground truth is for " \
                            f"{sorted(ALLOWED)} only"
            publishers = {i.node_name for i in scorer.get_publishers_info_by_topic(topic)}
            assert publishers == {"sim_node"}, (topic, publishers)
            checked.add(topic)
        else:
            # truth cannot leak under another name either
            assert not set(types) & TRUTH_TYPES, (topic, types)
    assert checked == truth_topics
