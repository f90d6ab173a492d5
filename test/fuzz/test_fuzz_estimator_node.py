"""estimator_node against hostile taxel and spike streams: alive, bounded, and right afterwards.

Hostile messages go to both of a digit's inputs (taxels and spikes), with scene
resets between; afterwards a reset and a valid stream must give exactly the
estimates a fresh core computes on it.
"""

from __future__ import annotations

import numpy as np
from dexgrip_interfaces.msg import AfferentSpikes, SlipEstimate, TaxelArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosfuzz import Fuzzer, rss_mb
from std_msgs.msg import Header

from dexgrip_ros import topics
from dexgrip_ros.afferents.model import AfferentPopulation
from dexgrip_ros.core.sensing import TaxelBlock, UnitTable
from dexgrip_ros.estimation.online import OnlineEstimators
from dexgrip_ros.estimator_node import EstimatorNode
from dexgrip_ros.msgconv import (
    slip_from_msg,
    slip_to_msg,
    spikes_from_msg,
    spikes_to_msg,
    taxels_from_msg,
    taxels_to_msg,
)

ROWS, COLS, N, TICKS = 5, 7, 10, 10
DIGITS = topics.DIGITS


def valid_streams() -> dict[str, list[tuple[TaxelArray, AfferentSpikes]]]:
    """Per digit and tick: a press that starts to slide, as the graph would send it."""
    out = {}
    for j, d in enumerate(DIGITS):
        pop = AfferentPopulation(ROWS, COLS, pitch_m=1e-3, dt=1e-3, seed=j)
        units = UnitTable.from_units(pop.units)
        out[d] = []
        for k in range(TICKS):
            t = (k * N + np.arange(N)) * 1e-3
            fz = np.broadcast_to(np.clip((t - 0.01) / 0.05, 0, 1)[:, None, None] * 0.05,
                                 (N, ROWS, COLS)).astype(np.float32)
            fx = (fz * 0.6 * (t[:, None, None] > 0.06)).astype(np.float32)
            block = TaxelBlock(d, k, k * N * 1e-3, 1e-3, 1e-3, fz, fx, np.zeros_like(fz))
            spikes = pop.process(fz, fx, block.shear_y_n, t0=block.stamp)
            out[d].append((taxels_to_msg(block), spikes_to_msg(d, units, spikes)))
    return out


def expected(data) -> dict[str, list]:
    core = OnlineEstimators(friction_model=False)
    out = []
    for k in range(TICKS):
        for d in DIGITS:
            out += core.add_taxels(taxels_from_msg(data[d][k][0]))
            out += core.add_spikes(*spikes_from_msg(data[d][k][1]))
    return {d: [slip_from_msg(slip_to_msg(e)) for e in out if e.digit == d] for d in DIGITS}


class Peer:
    def __init__(self, ros) -> None:
        self.node = ros.add(Node("fuzz_est_peer", context=ros.context))
        self.pub = {(d, kind): self.node.create_publisher(t, topic, topics.STREAM_QOS)
                    for d in DIGITS
                    for kind, t, topic in (("taxels", TaxelArray, topics.taxels(d)),
                                           ("spikes", AfferentSpikes, topics.spikes(d)))}
        self.reset = self.node.create_publisher(Header, topics.SCENE_RESET, topics.LATCHED_QOS)
        self.got = {d: [] for d in DIGITS}
        for d in DIGITS:
            self.node.create_subscription(SlipEstimate, topics.slip_estimate(d),
                                          self.got[d].append, topics.STREAM_QOS)


def run_valid(ros, peer, data) -> dict[str, list]:
    start = {d: len(peer.got[d]) for d in DIGITS}
    peer.reset.publish(Header(frame_id="fuzz"))
    ros.spin_until(lambda: False, 0.3)
    for k in range(TICKS):
        for d in DIGITS:
            peer.pub[(d, "taxels")].publish(data[d][k][0])
            peer.pub[(d, "spikes")].publish(data[d][k][1])
    assert ros.spin_until(lambda: all(len(peer.got[d]) >= start[d] + TICKS for d in DIGITS),
                          15.0)
    return {d: [slip_from_msg(m) for m in peer.got[d][start[d]:]] for d in DIGITS}


def test_hostile_streams_leave_the_estimator_alive_bounded_and_right(ros, fuzz_n):
    node = ros.add(EstimatorNode(context=ros.context, parameter_overrides=[
        Parameter("friction_model", value="none")]))
    peer = Peer(ros)
    assert ros.spin_until(lambda: all(p.get_subscription_count() > 0 for p in peer.pub.values())
                          and all(peer.node.count_publishers(topics.slip_estimate(d)) > 0
                                  for d in DIGITS))
    data = valid_streams()
    want = expected(data)
    assert run_valid(ros, peer, data) == want
    fuzzer = Fuzzer(seed=11, max_len=200_000)
    bases = {kind: data["thumb"][3][i] for i, kind in enumerate(("taxels", "spikes"))}
    for _ in range(topics.STREAM_QOS.depth):         # DDS buffers at their largest first
        for kind in ("taxels", "spikes"):
            peer.pub[("thumb", kind)].publish(fuzzer.largest(bases[kind]))
        ros.spin_until(lambda: False, 0.0)
    ros.spin_until(lambda: False, 0.5)
    rss0 = rss_mb()
    streams = {kind: fuzzer.stream(bases[kind], fuzz_n) for kind in bases}
    for i in range(fuzz_n):
        if i % 50 == 0:
            peer.reset.publish(Header(frame_id="fuzz"))
        for kind, stream in streams.items():
            peer.pub[("thumb", kind)].publish(next(stream))
        ros.spin_until(lambda: False, 0.0)
        if i % 25 == 0:
            ros.spin_until(lambda: False, 0.05)
    ros.spin_until(lambda: False, 1.0)
    assert node.rejected > 0                                  # the checks did fire
    assert rss_mb() - rss0 < 20.0
    assert run_valid(ros, peer, data) == want                 # right afterwards
