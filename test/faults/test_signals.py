"""SIGKILL and SIGSTOP/SIGCONT of each node at a random tick of a lockstep scripted lift.

Specified outcomes:

- a stalled (stopped or killed) sim_node or afferent_node: the client's next
  ``step`` raises :class:`LockstepTimeout` within its timeout, with one line
  naming the node whose streams did not deliver the tick (sim_node stalls every
  stream, afferent_node only the spikes); never a hang;
- after SIGCONT (within the DDS lease, 20 s) the same tick is stepped again
  and the lift completes: every stream delivered every tick exactly once, in
  order (none lost, none doubled), and afferent_node counted no lost taxel message;
- stopped for longer than its DDS lease, a node is dropped by its peers and the
  tick's messages to it are gone: the tick times out again, the resumed node is
  not matched again (the readiness check names the hops), a restart recovers;
- a SIGKILLed afferent_node, started again, serves the lift from the next scene
  reset on (every tick of every stream, spikes of every class);
- a SIGKILLed or stopped recorder_node never stalls the lift (it is not a
  lockstep peer); the killed one's bag is readable to its last flushed chunk
  after ``dexgrip bag repair`` (the full check of that is
  test/graph/test_bags.py::test_sigkilled_recording_readable_after_repair).

memory_node killed during a stream of updates loses no acknowledged update:
test/graph/test_memory_graph.py::test_sigkill_loses_no_acknowledged_update.
"""

from __future__ import annotations

import random
import signal
import time

import pytest

from dexgrip_ros import topics
from dexgrip_ros.afferents.params import CLASS_NAMES
from dexgrip_ros.lockstep import LockstepTimeout, lift_outcome, scene_request

from .conftest import AFFERENT_ARGS, SEED, send, start_lift

TICKS = 60            # 0.6 s of the script: preload and load, the pads in contact
FAULT_TIMEOUT_S = 2.0
#: Bound of a step outside an injected fault (s): a loaded 2-core machine's tick.
STEP_UNDER_LOAD_S = 20.0
RNG = random.Random(12)


def _fault_tick() -> int:
    return RNG.randrange(5, TICKS - 10)


def _timeout_line(lift, k: int) -> str:
    t0 = time.monotonic()
    with pytest.raises(LockstepTimeout) as err:
        lift.client.step(lift.command(k), timeout=FAULT_TIMEOUT_S)
    assert time.monotonic() - t0 < FAULT_TIMEOUT_S + 2.0     # no hang past the timeout
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"lockstep: tick {k} not complete"), text
    return text


STALLS = {   # node -> (its process in the lift, what the timeout names, what it must not)
    "sim_node": ("sim", "sim_node (taxels/thumb, taxels/finger); "
                        "afferent_node (spikes/thumb, spikes/finger)", None),
    "afferent_node": ("afferent", "from afferent_node (spikes/thumb, spikes/finger)",
                      "sim_node"),
}


# Both cases are in the slow tier (make faults): the sim_node case failed once in five
# runs of make test on 2026-12-22 (after SIGCONT the client never received tick 35's
# taxels while afferent_node did; docs/ROBUSTNESS.md), cause not found yet.
@pytest.mark.parametrize("node", [
    pytest.param("sim_node", marks=pytest.mark.slow),
    pytest.param("afferent_node", marks=pytest.mark.slow)])
def test_sigstop_times_out_naming_the_node_and_sigcont_resumes_without_lost_or_doubled_tick(
        lift_default_lease, node):
    lift = lift_default_lease
    attr, named, not_named = STALLS[node]
    proc = getattr(lift, attr)
    k = _fault_tick()
    lift.run(k)
    send(proc, signal.SIGSTOP)
    try:
        text = _timeout_line(lift, k)
    finally:
        send(proc, signal.SIGCONT)
    lift.graph.spin_until(lambda: False, 1.0)         # tick k comes in late, before the retry
    assert named in text, text
    assert not_named is None or not_named not in text, text
    lift.run(TICKS)                                   # step k again, then on to the end
    assert lift.ticks() == {name: list(range(TICKS)) for name in lift.client.received}
    out = lift.afferent.output()
    assert "lost" not in out and "dropped" not in out, out


@pytest.mark.slow
def test_a_stop_longer_than_the_dds_lease_needs_a_restart_of_the_node(lift):
    # The nodes announce a 1 s lease: stopped for 3 s, afferent_node is dropped by
    # its peers and the volatile taxel messages of the tick are gone for it. What
    # was found: once resumed it is not matched again by its peers (FastDDS; not within
    # 30 s in a first try), so the readiness check names the hops, and only a restart of
    # the node (then a scene reset) brings the lift back.
    k = _fault_tick()
    lift.run(k)
    send(lift.afferent, signal.SIGSTOP)
    try:
        lift.graph.spin_until(lambda: False, 3.0)
    finally:
        send(lift.afferent, signal.SIGCONT)
    assert "from afferent_node (spikes/thumb, spikes/finger)" in _timeout_line(lift, k)
    request, lift.spec = scene_request("plastic", seed=SEED)
    assert lift.client.reset_scene(request).success
    with pytest.raises(LockstepTimeout) as err:
        lift.client.wait_ready(timeout=10)
    assert "/sim_node's publisher on /tactile/thumb/taxels does not see /afferent_node" in \
        str(err.value), err.value
    send(lift.afferent, signal.SIGKILL)
    assert lift.wait_gone("afferent_node")
    lift.afferent = lift.graph.start("dexgrip_ros.afferent_node", *AFFERENT_ARGS)
    assert lift.client.reset_scene(request).success
    lift.client.ready = False
    lift.run(TICKS)
    assert lift.ticks() == {name: list(range(TICKS)) for name in lift.client.received}


@pytest.mark.slow
@pytest.mark.parametrize("node", list(STALLS))
def test_sigkill_times_out_naming_the_node(lift, node):
    attr, named, not_named = STALLS[node]
    k = _fault_tick()
    lift.run(k)
    send(getattr(lift, attr), signal.SIGKILL)
    text = _timeout_line(lift, k)
    assert named in text, text
    assert not_named is None or not_named not in text, text


@pytest.mark.slow
def test_a_restarted_afferent_node_serves_from_the_next_scene_reset(lift):
    k = _fault_tick()
    lift.run(k)
    send(lift.afferent, signal.SIGKILL)
    assert "afferent_node (spikes" in _timeout_line(lift, k)
    assert lift.wait_gone("afferent_node")
    lift.afferent = lift.graph.start("dexgrip_ros.afferent_node", *AFFERENT_ARGS)
    request, lift.spec = scene_request("plastic", seed=SEED)
    assert lift.client.reset_scene(request).success
    lift.client.ready = False                       # the next step waits for the new peer
    lift.run(TICKS)
    assert lift.ticks() == {name: list(range(TICKS)) for name in lift.client.received}
    spikes = lift_outcome(lift.client.received)["spikes"]
    assert set(spikes) == set(CLASS_NAMES.values()) and min(spikes.values()) > 0, spikes


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP], ids=["SIGKILL", "SIGSTOP"])
def test_a_killed_or_stopped_recorder_never_stalls_the_lift(graph, short_lease, tmp_path, sig,
                                                            capsys):
    from dexgrip_ros.cli import main as dexgrip

    bag = tmp_path / "bag"
    recorder = graph.start("dexgrip_ros.recorder_node", "--ros-args", "-p", f"output:={bag}",
                           "-p", "chunk_size:=4096", "-p", "flush_period_s:=0.1")
    lift = start_lift(graph)
    taxels = "/" + topics.taxels("thumb")
    assert graph.spin_until(lambda: any(
        ep.node_name == "recorder_node"
        for ep in graph.node.get_subscriptions_info_by_topic(taxels)), 30), recorder.output()
    k = _fault_tick()
    lift.run(k)
    graph.spin_until(lambda: False, 0.3)          # a flush or two of the recorder
    send(recorder, sig)
    # no step waits on the recorder: stopped, it would hold a step that waited on it for
    # good, so any bound tells. The bound is a loaded machine's: this case's 2 s bound
    # failed once in a few runs (one tick of 2.35 s among ticks of 30-60 ms, at load
    # average 8: docs/ROBUSTNESS.md)
    lift.run(TICKS, timeout=STEP_UNDER_LOAD_S)
    assert lift.ticks() == {name: list(range(TICKS)) for name in lift.client.received}
    if sig == signal.SIGSTOP:
        send(recorder, signal.SIGCONT)
        assert recorder.stop(signal.SIGINT) == 0, recorder.output()
        assert (bag / "metadata.yaml").exists()
    else:
        assert dexgrip(["bag", "repair", str(bag)]) == 0
    capsys.readouterr()
    assert dexgrip(["bag", "info", str(bag)]) == 0, capsys.readouterr().err
    assert recorded_ticks(bag, taxels)[:k] == list(range(k))   # flushed before the fault


def recorded_ticks(bag, topic: str) -> list[int]:
    """Ticks of ``topic``'s messages in a complete bag, in log order."""
    from dexgrip_ros.bags.reader import open_bag

    with open_bag(bag) as b:
        return [m.tick for _t, _ns, m in b.decoded([topic])]
