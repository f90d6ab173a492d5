"""DDS delays and drops between sim_node and afferent_node, through a test-only relay node.

afferent_node's taxel inputs are remapped (``--ros-args -r``) to the relay's
outputs; the relay (in this process) forwards sim_node's taxel messages as
raw CDR, late by ``delay_s`` or dropping every ``drop_every``-th message of
the thumb. Specified outcomes:

- dropped: the lockstep client's step of the dropped tick raises
  LockstepTimeout naming afferent_node's thumb spikes only; and afferent_node
  reports the loss (``thumb: 1 taxel message(s) lost before tick N+1``) while
  the spike stream goes on with every other tick;
- delayed by 30 ms: the lift completes, every tick exactly once, each tick
  taking at least the delay, and afferent_node reports nothing lost.
"""

from __future__ import annotations

import collections
import time

import pytest
from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray
from rclpy.node import Node

from dexgrip_ros import topics
from dexgrip_ros.lockstep import (
    AFFERENT_NODE,
    SIM_NODE,
    Hop,
    LockstepClient,
    LockstepTimeout,
    Stream,
    spike_stream,
    taxel_stream,
)
from dexgrip_ros.nodeutil import EndpointReporter

from .conftest import AFFERENT_ARGS, Lift, start_lift, tick_of

RELAY = "taxel_relay"
DROP_EVERY = 25


def relayed(digit: str) -> str:
    return f"relay/{topics.taxels(digit)}"


class TaxelRelay(Node):
    """Forwards each digit's taxels to ``relay/...``: late, or dropping every Nth thumb one."""

    def __init__(self, context, delay_s: float = 0.0, drop_every: int = 0) -> None:
        super().__init__(RELAY, context=context)
        self.delay_s, self.drop_every = delay_s, drop_every
        self.seen = collections.Counter()
        self.dropped: list[int] = []          # indices (= ticks) of the dropped thumb messages
        self.queue: collections.deque = collections.deque()
        self.out = {}
        for d in topics.DIGITS:
            self.out[d] = self.create_publisher(TaxelArray, relayed(d), topics.STREAM_QOS)
            self.create_subscription(TaxelArray, topics.taxels(d),
                                     lambda data, d=d: self._on(d, data), topics.STREAM_QOS,
                                     raw=True)
        self.create_timer(0.002, self._release)
        EndpointReporter(self)

    def _on(self, digit: str, data: bytes) -> None:
        i = self.seen[digit]
        self.seen[digit] += 1
        if digit == "thumb" and self.drop_every and i % self.drop_every == self.drop_every - 1:
            self.dropped.append(i)
            return
        self.queue.append((time.monotonic() + self.delay_s, digit, data))
        self._release()

    def _release(self) -> None:
        now = time.monotonic()
        while self.queue and self.queue[0][0] <= now:
            _due, digit, data = self.queue.popleft()
            self.out[digit].publish(data)


def relay_lift(graph, streams=None, **relay) -> tuple[Lift, TaxelRelay]:
    node = TaxelRelay(graph.context, **relay)
    graph.executor.add_node(node)
    remaps = []
    for d in topics.DIGITS:
        remaps += ["-r", f"/{topics.taxels(d)}:=/{relayed(d)}"]
    hops = [Hop(topics.taxels(d), SIM_NODE, RELAY) for d in topics.DIGITS]
    hops += [Hop(relayed(d), RELAY, AFFERENT_NODE) for d in topics.DIGITS]
    hops.append(Hop(topics.SCENE_RESET, SIM_NODE, AFFERENT_NODE))
    lift = start_lift(graph, afferent_args=(*AFFERENT_ARGS, *remaps),
                      client=lambda: LockstepClient(graph.node, graph.executor, streams=streams,
                                                    peer_hops=hops))
    return lift, node


def test_a_dropped_taxel_message_times_out_naming_the_afferent_spikes(graph, short_lease):
    lift, relay = relay_lift(graph, drop_every=DROP_EVERY)
    lift.run(DROP_EVERY - 1)
    with pytest.raises(LockstepTimeout) as err:
        lift.client.step(lift.command(DROP_EVERY - 1), timeout=2.0)
    assert str(err.value).endswith(f"no message of tick {DROP_EVERY - 1} from "
                                   "afferent_node (spikes/thumb)"), err.value
    assert relay.dropped == [DROP_EVERY - 1]


@pytest.mark.slow
def test_afferent_node_reports_the_lost_messages(graph, short_lease):
    taxels_only = [Stream(taxel_stream(d), TaxelArray, topics.taxels(d), SIM_NODE)
                   for d in topics.DIGITS]
    lift, relay = relay_lift(graph, streams=taxels_only, drop_every=DROP_EVERY)
    spikes = {d: [] for d in topics.DIGITS}
    for d in topics.DIGITS:
        graph.node.create_subscription(AfferentSpikes, topics.spikes(d), spikes[d].append,
                                       topics.STREAM_QOS)
    ticks = DROP_EVERY + 15                  # one drop (tick DROP_EVERY - 1)
    lift.run(ticks)
    assert graph.spin_until(lambda: len(spikes["finger"]) >= ticks
                            and len(spikes["thumb"]) >= ticks - 1, 10)
    assert relay.dropped == [DROP_EVERY - 1]
    assert [tick_of(m) for m in spikes["thumb"]] == [k for k in range(ticks) if k != DROP_EVERY - 1]
    assert [tick_of(m) for m in spikes["finger"]] == list(range(ticks))
    out = lift.afferent.output()
    assert (f"thumb: 1 taxel message(s) lost before tick {DROP_EVERY} "
            "(1 since the scene reset") in out, out
    assert "finger:" not in out.split("lost")[0].splitlines()[-1], out


@pytest.mark.slow
def test_a_delayed_taxel_stream_slows_the_lift_and_loses_nothing(graph, short_lease):
    lift, _relay = relay_lift(graph, delay_s=0.03)
    lift.run(30)
    assert lift.ticks() == {name: list(range(30)) for name in lift.client.received}
    assert min(lift.client.tick_s) >= 0.03
    assert "lost" not in lift.afferent.output()
    assert spike_stream("thumb") in lift.client.received
