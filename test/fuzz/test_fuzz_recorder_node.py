"""recorder_node against hostile streams: every message recorded byte for byte, memory bounded.

The recorder never decodes what it records (raw CDR of whatever arrives), so its
risk is in what it keeps: N hostile messages on each of three of the graph's topics
(taxels, spikes, grip commands; mutants and randoms, oversized arrays and strings)
must all be in the bag afterwards, in order, each exactly the bytes DDS delivered,
the bag readable, and the recorder's RSS grown by < 20 MB (its chunk buffer is
bounded, nothing else is kept per message).
"""

from __future__ import annotations

import hashlib

from dexgrip_interfaces.msg import AfferentSpikes, GripCommand, TaxelArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosfuzz import Fuzzer, rss_mb
from test_fuzz_afferent_node import press_msg  # the fuzz tier's valid taxels

from dexgrip_ros import topics
from dexgrip_ros.bags.reader import open_bag
from dexgrip_ros.recorder_node import RecorderNode


def digest(data) -> bytes:
    return hashlib.blake2b(bytes(data), digest_size=16).digest()


def test_hostile_streams_are_recorded_byte_for_byte_with_bounded_memory(ros, tmp_path, fuzz_n):
    bag = tmp_path / "bag"
    spikes = AfferentSpikes(digit="thumb", bin_width_s=1e-3, num_bins=10)
    streams = {
        "/" + topics.taxels("thumb"): (TaxelArray, press_msg(3), topics.STREAM_QOS),
        "/" + topics.spikes("thumb"): (AfferentSpikes, spikes, topics.STREAM_QOS),
        "/" + topics.GRIP_COMMAND: (GripCommand, GripCommand(tick=3), topics.COMMAND_QOS)}
    rec = ros.add(RecorderNode(context=ros.context, parameter_overrides=[
        Parameter("output", value=str(bag)), Parameter("discovery_period_s", value=0.05),
        Parameter("topics", value=list(streams)),        # these only (not /rosout)
        Parameter("chunk_size", value=1 << 20), Parameter("flush_period_s", value=0.2)]))
    peer = ros.add(Node("fuzz_rec_peer", context=ros.context))
    pubs = {t: peer.create_publisher(cls, t, qos) for t, (cls, _b, qos) in streams.items()}
    # what DDS delivered, as a second raw reader got it (CDR padding bytes are not the
    # message's: serialize_message leaves old buffer bytes there, a publisher zeroes them)
    sent: dict[str, list[bytes]] = {t: [] for t in streams}
    deep = QoSProfile(depth=10_000, reliability=ReliabilityPolicy.RELIABLE)  # as deep
    for t, (cls, _b, _q) in streams.items():                        # as the recorder's (1000)
        peer.create_subscription(cls, t, lambda data, t=t: sent[t].append(digest(data)), deep,
                                 raw=True)
    assert ros.spin_until(lambda: set(streams) == set(rec._recording)
                          and all(p.get_subscription_count() == 2 for p in pubs.values()), 20.0)
    fuzzer = Fuzzer(seed=31, max_len=20_000)
    for _ in range(10):                                  # the recorder's buffers at their largest
        for t, (_c, base, _q) in streams.items():
            m = fuzzer.largest(base)
            pubs[t].publish(m)
        ros.spin_until(lambda: False, 0.02)
    assert ros.spin_until(lambda: all(len(v) == 10 for v in sent.values()), 20.0)
    ros.spin_until(lambda: False, 0.5)
    rss0 = rss_mb()
    gens = {t: fuzzer.stream(base, fuzz_n) for t, (_c, base, _q) in streams.items()}
    for i in range(fuzz_n):
        for t, gen in gens.items():
            pubs[t].publish(next(gen))
        # paced by the witness: a KEEP_LAST writer overwrites what a slow reader has not
        # acknowledged yet, and this test is about what the recorder keeps, not DDS's queues
        assert ros.spin_until(lambda i=i: all(len(v) >= 11 + i for v in sent.values()), 20.0)
    total = sum(map(len, sent.values()))
    assert ros.spin_until(lambda: rec.bag.message_count >= total, 30.0), \
        f"{rec.bag.message_count} of {total} recorded"
    grown = rss_mb() - rss0
    ros.nodes.remove(rec)
    ros.executor.remove_node(rec)
    rec.destroy_node()                                   # closes the bag
    got: dict[str, list[bytes]] = {t: [] for t in streams}
    with open_bag(bag) as b:
        for topic, _log, _pub, data in b.messages():
            got.setdefault(topic, []).append(digest(data))
    print(f"recorder_node fuzz: {fuzz_n} messages on each of {len(streams)} topics, "
          f"{sum(map(len, got.values()))} recorded, RSS grew {grown:.2f} MB")
    for t in streams:
        assert len(sent[t]) == 10 + fuzz_n, (t, len(sent[t]))      # none lost on the way
        assert len(got[t]) == len(sent[t]), (t, len(got[t]), len(sent[t]))
        assert got[t] == sent[t], t                      # in order, byte for byte
    assert grown < 20.0, f"RSS grew {grown:.1f} MB"
