"""afferent_node against hostile taxel streams: alive, bounded, and right afterwards.

After each hostile stream the node gets a scene reset and a fixed valid press;
its spikes must equal those of a fresh node (same seed) given the same press.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosfuzz import Fuzzer, rss_mb
from std_msgs.msg import Header

from dexgrip_ros import topics
from dexgrip_ros.afferent_node import AfferentNode
from dexgrip_ros.msgconv import to_field

ROWS, COLS, N, DT = 5, 7, 10, 1e-3


def press_msg(k: int, digit: str = "thumb") -> TaxelArray:
    """Message k of a valid 100 ms press ramp (plausible forces on every field)."""
    t = (k * N + np.arange(N)) * DT
    normal = np.clip((t - 0.01) / 0.1, 0.0, 1.0)[:, None, None] * np.full((ROWS, COLS), 0.05)
    shape = (N, ROWS, COLS)
    msg = TaxelArray(digit=digit, tick=k, rows=ROWS, cols=COLS, pitch_m=1e-3,
                     sample_period_s=DT, num_samples=N)
    stamp = k * N * DT
    msg.header.stamp = Time(sec=int(stamp), nanosec=int(round((stamp % 1) * 1e9)))
    msg.normal_n = to_field(np.broadcast_to(normal, shape), np.float32)
    msg.shear_x_n = to_field(0.1 * np.broadcast_to(normal, shape), np.float32)
    msg.shear_y_n = to_field(np.zeros(shape), np.float32)
    for name, kind in TaxelArray.get_fields_and_field_types().items():
        if kind == "sequence<uint8>":                    # per-taxel flags, where present
            setattr(msg, name, to_field(np.zeros(shape), np.uint8))
    return msg


class Peer:
    """Publishes to one digit's taxel topic and the reset topic; collects its spikes."""

    def __init__(self, ros, name: str, digit: str = "thumb") -> None:
        self.node = ros.add(Node(name, context=ros.context))
        self.taxels = self.node.create_publisher(TaxelArray, topics.taxels(digit),
                                                 topics.STREAM_QOS)
        self.reset = self.node.create_publisher(Header, topics.SCENE_RESET, topics.LATCHED_QOS)
        self.spikes: list = []
        self.node.create_subscription(AfferentSpikes, topics.spikes(digit), self.spikes.append,
                                      topics.STREAM_QOS)


def press_spikes(ros, peer: Peer, n_msgs: int = 15) -> list[tuple]:
    """Reset, then the valid press: every output message's events."""
    start = len(peer.spikes)
    peer.reset.publish(Header(frame_id="fuzz"))
    ros.spin_until(lambda: False, 0.3)                   # the reset lands first
    for k in range(n_msgs):
        peer.taxels.publish(press_msg(k))
    assert ros.spin_until(lambda: len(peer.spikes) >= start + n_msgs, 15.0), \
        f"{len(peer.spikes) - start} of {n_msgs} spike messages after the stream"
    return [(tuple(m.spike_unit), tuple(m.spike_bin), m.num_bins)
            for m in peer.spikes[start:start + n_msgs]]


def test_hostile_taxel_streams_leave_the_node_alive_bounded_and_right(ros, fuzz_n):
    params = [Parameter("seed", value=5)]
    node = ros.add(AfferentNode(context=ros.context, parameter_overrides=params))
    peer = Peer(ros, "fuzz_peer")
    assert ros.spin_until(lambda: peer.taxels.get_subscription_count() > 0
                          and peer.node.count_publishers(topics.spikes("thumb")) > 0)
    reference = press_spikes(ros, peer)
    assert sum(len(u) for u, _, _ in reference) > 0          # the press does make spikes
    fuzzer = Fuzzer(seed=7, max_len=200_000)
    # Memory: the DDS histories (depth 100, both ends in this process) keep payload
    # buffers at the largest sample each slot held; fill them first, so what grows
    # afterwards is what the node keeps.
    for _ in range(2 * topics.STREAM_QOS.depth):
        peer.taxels.publish(fuzzer.largest(press_msg(3)))
        ros.spin_until(lambda: False, 0.0)
    ros.spin_until(lambda: False, 0.5)
    rss0 = rss_mb()
    sent = 0
    for i, msg in enumerate(fuzzer.stream(press_msg(3), fuzz_n)):
        if i % 50 == 0:                  # new populations from hostile first messages too
            peer.reset.publish(Header(frame_id="fuzz"))
        peer.taxels.publish(msg)
        sent += 1
        ros.spin_until(lambda: False, 0.0)
        if i % 25 == 0:                  # keep the queue short: every message is taken
            ros.spin_until(lambda: False, 0.05)
    ros.spin_until(lambda: False, 1.0)
    assert sent == fuzz_n
    assert node.rejected > 0                                   # the checks did fire
    grown = rss_mb() - rss0
    print(f"afferent_node fuzz: {fuzz_n} taxel messages, {node.rejected} rejected, "
          f"RSS grew {grown:.2f} MB")   # make fuzz's figures
    assert grown < 20.0, f"RSS grew {grown:.1f} MB"
    assert press_spikes(ros, peer) == reference                # right afterwards


def test_a_reset_topic_flood_is_harmless(ros, fuzz_n):
    node = ros.add(AfferentNode(context=ros.context))
    peer = Peer(ros, "fuzz_reset_peer")
    assert ros.spin_until(lambda: peer.taxels.get_subscription_count() > 0)
    fuzzer = Fuzzer(seed=8)
    for msg in fuzzer.stream(Header(frame_id="x"), fuzz_n):
        peer.reset.publish(msg)
        ros.spin_until(lambda: False, 0.0)
    assert press_spikes(ros, peer) == press_spikes(ros, peer)   # deterministic after resets
    assert not node.populations or all(p.rows == ROWS for p in node.populations.values())
