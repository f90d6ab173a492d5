"""recorder_node in-process: late topics, filters, QoS matched to each publisher, bad input."""

from __future__ import annotations

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from dexgrip_ros.bags.reader import open_bag
from dexgrip_ros.errors import UserError
from dexgrip_ros.recorder_node import RecorderNode

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def recorder(ros, **params) -> RecorderNode:
    return RecorderNode(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])


def test_late_topics_filters_and_matched_qos(ros, tmp_path):
    rec = ros.add(recorder(ros, output=str(tmp_path / "bag"), topics=["/a/*"],
                           exclude=["/a/skip"], discovery_period_s=0.05))
    peer = ros.add(Node("peer", context=ros.context))
    ros.spin_until(lambda: False, timeout=0.3)  # the recorder runs before any topic exists
    # A latched message published before the recorder can have subscribed: only a
    # transient-local subscription (matched to this publisher) still gets it.
    latched = peer.create_publisher(String, "/a/latched", LATCHED)
    latched.publish(String(data="before"))
    best = peer.create_publisher(String, "/a/best_effort", BEST_EFFORT)
    skip = peer.create_publisher(String, "/a/skip", 10)
    other = peer.create_publisher(String, "/b/other", 10)
    assert ros.spin_until(lambda: best.get_subscription_count() > 0
                          and latched.get_subscription_count() > 0, timeout=10)
    ros.spin_until(lambda: False, timeout=0.3)
    for k in range(5):
        best.publish(String(data=f"b{k}"))
        skip.publish(String(data="x"))
        other.publish(String(data="y"))
        ros.spin_until(lambda: False, timeout=0.02)
    ros.spin_until(lambda: False, timeout=0.5)
    assert skip.get_subscription_count() == 0 and other.get_subscription_count() == 0
    ros.nodes.remove(rec)
    ros.executor.remove_node(rec)
    rec.destroy_node()  # closes the bag

    with open_bag(tmp_path / "bag") as bag:
        assert set(bag.topics) == {"/a/latched", "/a/best_effort"}
        assert bag.topics["/a/latched"] == "std_msgs/msg/String"
        msgs = {}
        for topic, _t, msg in bag.decoded():
            msgs.setdefault(topic, []).append(msg.data)
        assert bag.qos_profiles("/a/latched")[0]["durability"] == "transient_local"
        assert bag.qos_profiles("/a/best_effort")[0]["reliability"] == "best_effort"
    assert msgs["/a/latched"] == ["before"]
    assert msgs["/a/best_effort"] == [f"b{k}" for k in range(5)]


def test_bad_parameters_stop_the_recorder_with_one_line(ros, tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(UserError, match="cannot create bag directory"):
        recorder(ros, output=str(tmp_path / "file" / "bag"))
    with pytest.raises(UserError, match="not a topic name"):
        recorder(ros, output=str(tmp_path / "b2"), topics=["two words"])
    with pytest.raises(UserError, match="compression"):
        recorder(ros, output=str(tmp_path / "b3"), compression="gzip")
