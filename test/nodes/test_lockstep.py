"""The lockstep client waits for named peers matched both ways, not subscriber counts."""

import pytest
from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray
from rclpy.node import Node
from rclpy.parameter import Parameter

from dexgrip_ros import topics
from dexgrip_ros.afferent_node import AfferentNode
from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.lockstep import Hop, LockstepClient, LockstepTimeout, taxel_stream
from dexgrip_ros.sim_node import SimNode

SMALL = [Parameter("lockstep", value=True), Parameter("rows", value=3),
         Parameter("cols", value=19)]


def test_a_recorder_does_not_stand_in_for_the_afferent_node(ros):
    ros.add(SimNode(context=ros.context, parameter_overrides=SMALL))
    # A recorder: subscribes to the taxels (two subscribers per taxel topic, as the old
    # count check wanted) and even publishes on the spike topics.
    recorder = ros.add(Node("recorder", context=ros.context))
    for d in topics.DIGITS:
        recorder.create_subscription(TaxelArray, topics.taxels(d), lambda m: None,
                                     topics.STREAM_QOS)
        recorder.create_publisher(AfferentSpikes, topics.spikes(d), topics.STREAM_QOS)
    client = LockstepClient(ros.add(Node("controller", context=ros.context)), ros.executor)
    with pytest.raises(LockstepTimeout) as err:
        client.wait_ready(timeout=3.0)
    assert "/afferent_node: no answer to the readiness probe" in str(err.value)
    assert client.tick == 0 and not client.received[taxel_stream("thumb")]

    ros.add(AfferentNode(context=ros.context))
    client.wait_ready(timeout=20.0)
    assert client.missing() == []
    for k in range(3):
        msgs = client.step(GripCommand(grip_force_n=1.0))
        assert msgs[taxel_stream("thumb")].tick == k
    assert client.tick == 3 and len(client.tick_s) == 3


def test_missing_names_the_unmatched_side(ros):
    ros.add(SimNode(context=ros.context, parameter_overrides=SMALL))
    ros.add(AfferentNode(context=ros.context))
    client = LockstepClient(ros.add(Node("controller", context=ros.context)), ros.executor)
    client.wait_ready(timeout=20.0)
    # A hop nobody provides: each end is named, with the side that is missing.
    client.hops.append(Hop(topics.GRIP_COMMAND, "sim_node", "afferent_node"))
    problems = client.missing()
    assert problems == ["/sim_node has no publisher on /grip/command",
                        "/afferent_node has no subscription on /grip/command"]


def test_a_malformed_endpoints_report_is_dropped_not_fatal(ros):
    """Anyone can publish on graph/endpoints: a report whose 'matched' is not a count (or
    that mixes nodes) is dropped with a warning, one of a node no hop names is not kept
    (invented names must not grow the reports without bound); the probe's owner lives on
    and still reads good reports."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from dexgrip_ros.lockstep import ReadinessProbe
    from dexgrip_ros.nodeutil import Endpoint, endpoints_to_msg

    owner = ros.add(Node("controller", context=ros.context))
    probe = ReadinessProbe(owner, [Hop("/t", "sim_node", "afferent_node")])
    pub = ros.add(Node("hostile", context=ros.context)).create_publisher(
        DiagnosticArray, topics.GRAPH_ENDPOINTS, topics.PROBE_QOS)
    bad = DiagnosticArray(status=[DiagnosticStatus(
        name="/t", message="publisher", hardware_id="/x",
        values=[KeyValue(key="matched", value="lots")])])
    mixed = endpoints_to_msg([Endpoint("/a", "publisher", "/t", 1, ()),
                              Endpoint("/b", "publisher", "/t", 1, ())], "p")
    good = endpoints_to_msg([Endpoint("/sim_node", "publisher", "/t", 2, ("/c",))], "p")
    stranger = endpoints_to_msg([Endpoint("/nobody", "publisher", "/t", 1, ())], "p")
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, timeout=10)
    for msg in (bad, mixed, stranger, good):
        pub.publish(msg)
    assert ros.spin_until(lambda: "/sim_node" in probe.reports, timeout=10)
    assert set(probe.reports) == {"/sim_node"}
    assert probe.reports["/sim_node"][0].matched == 2


def test_endpoints_from_msg_refuses_what_is_not_a_report():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from dexgrip_ros.errors import UserError
    from dexgrip_ros.nodeutil import endpoints_from_msg

    for value in ("lots", "-1", "1.5", "", "٣"):
        msg = DiagnosticArray(status=[DiagnosticStatus(
            name="/t", hardware_id="/x", values=[KeyValue(key="matched", value=value)])])
        with pytest.raises(UserError, match="not a whole number"):
            endpoints_from_msg(msg)
