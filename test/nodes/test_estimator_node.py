"""estimator_node in-process: a slip estimate per digit and tick, bad input dropped, resets."""

import numpy as np
import pytest
from dexgrip_interfaces.msg import AfferentSpikes, SlipEstimate, TaxelArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from dexgrip_ros import topics
from dexgrip_ros.afferents.model import AfferentPopulation
from dexgrip_ros.core.sensing import TaxelBlock, UnitTable
from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation.online import OnlineEstimators
from dexgrip_ros.estimator_node import EstimatorNode
from dexgrip_ros.msgconv import (
    slip_from_msg,
    slip_to_msg,
    spikes_from_msg,
    spikes_to_msg,
    taxels_from_msg,
    taxels_to_msg,
    to_time,
)

ROWS, COLS, N, TICKS = 5, 7, 10, 12
DIGITS = topics.DIGITS


def streams(seed=0):
    """Per digit and tick: (TaxelArray, AfferentSpikes) of a press that starts to slide."""
    rng = np.random.default_rng(seed)
    out = {}
    for j, d in enumerate(DIGITS):
        pop = AfferentPopulation(ROWS, COLS, pitch_m=1e-3, dt=1e-3, seed=j)
        units = UnitTable.from_units(pop.units)
        msgs = []
        for k in range(TICKS):
            t = (k * N + np.arange(N)) * 1e-3
            press = np.clip((t - 0.02) / 0.05, 0, 1)[:, None, None] * 0.05
            fz = (press + rng.normal(0, 2e-4, (N, ROWS, COLS))).astype(np.float32)
            slide = press * 0.5 * (t[:, None, None] > 0.08)
            fx = np.broadcast_to(slide, fz.shape).astype(np.float32)
            fy = np.zeros_like(fz)
            block = TaxelBlock(d, k, k * N * 1e-3, 1e-3, 1e-3, fz, fx, fy)
            spikes = pop.process(fz, fx, fy, t0=block.stamp)
            msg = taxels_to_msg(block)
            msg.tick = k
            msgs.append((msg, spikes_to_msg(d, units, spikes)))
        out[d] = msgs
    return out


@pytest.fixture
def graph(ros):
    node = ros.add(EstimatorNode(context=ros.context, parameter_overrides=[
        Parameter("friction_model", value="none")]))
    peer = ros.add(Node("peer", context=ros.context))
    pubs = {(d, kind): peer.create_publisher(t, topic, topics.STREAM_QOS)
            for d in DIGITS for kind, t, topic in (("taxels", TaxelArray, topics.taxels(d)),
                                                   ("spikes", AfferentSpikes, topics.spikes(d)))}
    reset = peer.create_publisher(Header, topics.SCENE_RESET, topics.LATCHED_QOS)
    got = {d: [] for d in DIGITS}
    for d in DIGITS:
        peer.create_subscription(SlipEstimate, topics.slip_estimate(d), got[d].append,
                                 topics.STREAM_QOS)
    assert ros.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs.values())
                          and all(peer.count_publishers(topics.slip_estimate(d)) > 0
                                  for d in DIGITS))
    return node, pubs, reset, got


def _expected(data):
    core = OnlineEstimators(friction_model=False)
    out = []
    for k in range(TICKS):
        for d in DIGITS:
            out += core.add_taxels(taxels_from_msg(data[d][k][0]))
        for d in DIGITS:
            out += core.add_spikes(*spikes_from_msg(data[d][k][1]))
    return {d: [e for e in out if e.digit == d] for d in DIGITS}


def _publish(pubs, data, ticks):
    for k in ticks:
        for d in DIGITS:
            pubs[(d, "spikes")].publish(data[d][k][1])     # spikes first: the node pairs them
            pubs[(d, "taxels")].publish(data[d][k][0])


def test_a_slip_estimate_per_digit_and_tick_as_the_core_computes(ros, graph):
    node, pubs, _, got = graph
    data = streams()
    _publish(pubs, data, range(TICKS))
    assert ros.spin_until(lambda: all(len(got[d]) == TICKS for d in DIGITS), 20)
    want = _expected(data)
    for d in DIGITS:
        est = [slip_from_msg(m) for m in got[d]]
        assert [e.tick for e in est] == list(range(TICKS))
        assert est == [slip_from_msg(slip_to_msg(e)) for e in want[d]]   # ns stamps
        assert got[d][0].header.frame_id == f"{d}_pad"
    assert max(e.share for e in want["thumb"]) > 0.0
    assert node.rejected == 0


def test_bad_messages_are_dropped_and_the_stream_goes_on(ros, graph):
    node, pubs, _, got = graph
    data = streams()
    bad = TaxelArray(digit="thumb", rows=ROWS, cols=COLS, num_samples=N, pitch_m=1e-3,
                     sample_period_s=1e-3)   # no samples: lengths do not match the grid
    pubs[("thumb", "taxels")].publish(bad)
    wrong = data["finger"][0][0]
    pubs[("thumb", "taxels")].publish(wrong)           # a finger message on the thumb topic
    spikes = AfferentSpikes(digit="thumb", bin_width_s=float("nan"), num_bins=N)
    pubs[("thumb", "spikes")].publish(spikes)
    assert ros.spin_until(lambda: node.rejected == 3, 10)
    _publish(pubs, data, range(TICKS))
    assert ros.spin_until(lambda: all(len(got[d]) == TICKS for d in DIGITS), 20)


def test_a_scene_reset_starts_the_ticks_over(ros, graph):
    node, pubs, reset, got = graph
    data = streams()
    _publish(pubs, data, range(4))
    assert ros.spin_until(lambda: all(len(got[d]) == 4 for d in DIGITS), 20)
    _publish(pubs, data, range(2))                    # tick 0 again: refused without a reset
    assert ros.spin_until(lambda: node.rejected >= 4, 10)
    reset.publish(Header(stamp=to_time(0.0)))
    assert ros.spin_until(lambda: node.core._next["thumb"] == -1, 10)
    _publish(pubs, data, range(TICKS))
    assert ros.spin_until(lambda: all(len(got[d]) == 4 + TICKS for d in DIGITS), 20)
    assert [m.tick for m in got["thumb"][4:]] == list(range(TICKS))


def test_a_bad_model_file_stops_the_node_at_start(ros, tmp_path):
    junk = tmp_path / "slip.pt"
    junk.write_bytes(b"not a model")
    with pytest.raises(UserError, match="unreadable or corrupt"):
        EstimatorNode(context=ros.context, parameter_overrides=[
            Parameter("slip_model", value=str(junk))])
    from dexgrip_ros.estimation.pipeline import model_paths

    thesis = model_paths("friction", "thesis")["trial"]
    with pytest.raises(UserError, match="not friction/grasp"):
        EstimatorNode(context=ros.context, parameter_overrides=[
            Parameter("friction_model", value=str(thesis))])
    with pytest.raises(UserError, match="not slip/loop|slip/loop"):
        EstimatorNode(context=ros.context, parameter_overrides=[
            Parameter("slip_model", value=str(thesis)), Parameter("friction_model",
                                                                  value="none")])


def test_the_onset_threshold_is_validated(ros, graph):
    node, *_ = graph
    ok = node.set_parameters([Parameter("onset_threshold", value=1.5)])[0]
    assert not ok.successful and "[0, 1)" in ok.reason or "range" in ok.reason
    assert node.set_parameters([Parameter("onset_threshold", value=0.3)])[0].successful
    assert node.core._threshold == 0.3
    assert all(e.threshold == 0.3 for e in node.core._slip.values())


def test_a_core_bug_is_logged_and_counted_and_the_node_goes_on(ros, graph, monkeypatch):
    """An unexpected error of the estimation core drops that message, not the node."""
    node, pubs, reset, got = graph
    data = streams()
    real = node.core.add_spikes
    calls = {"n": 0}

    def flaky(*args):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("injected core bug")
        return real(*args)

    monkeypatch.setattr(node.core, "add_spikes", flaky)
    _publish(pubs, data, range(4))
    assert ros.spin_until(lambda: node.faults == 1 and calls["n"] >= 8, 20)
    assert node.rejected == 0          # a bug is not bad input
    reset.publish(Header(stamp=to_time(0.0)))
    assert ros.spin_until(lambda: node.core._next["thumb"] == -1, 10)
    n0 = {d: len(got[d]) for d in DIGITS}
    _publish(pubs, data, range(TICKS))
    assert ros.spin_until(lambda: all(len(got[d]) == n0[d] + TICKS for d in DIGITS), 20)
    assert node.faults == 1
