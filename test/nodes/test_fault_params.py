"""Fault injection through node parameters (dexgrip_ros/faults.py): each fault is really
applied at the node's output, and the controller's constants are parameters."""

from __future__ import annotations

import numpy as np
from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray
from rclpy.node import Node
from rclpy.parameter import Parameter

from dexgrip_ros import topics
from dexgrip_ros.faults import dead_mask
from dexgrip_ros.msgconv import from_field, taxels_from_msg, taxels_to_msg

from .test_sim_node import N, command, start_lockstep


def test_dead_taxels_read_zero_at_sim_nodes_output(ros):
    sim, peer, cmd, got = start_lockstep(ros, rows=5, cols=9)
    res = sim.set_parameters([Parameter("fault.dead_taxels", value=0.4),
                              Parameter("fault.dead_taxel_seed", value=9)])
    assert all(r.successful for r in res)
    for k in range(20):                       # before a reset: the intact sensor
        cmd.publish(command(k, grip=2.0))
        assert ros.spin_until(lambda k=k: len(got["thumb"]) == k + 1 == len(got["finger"]))
    m = dead_mask(5, 9, 0.4, 9, 0)
    before = from_field(got["thumb"][-1].normal_n, np.float32).reshape(N, 5, 9)
    assert np.all(before[:, m] != 0), "alive: every taxel reads force or sensor noise"
    sim._reset(sim.world.spec)                # the fault applies from the next scene
    got["thumb"].clear()
    got["finger"].clear()
    for k in range(20):
        cmd.publish(command(k, grip=2.0))
        assert ros.spin_until(lambda k=k: len(got["thumb"]) == k + 1 == len(got["finger"]))
    for j, d in enumerate(("thumb", "finger")):
        block = taxels_from_msg(got[d][-1])
        mask = dead_mask(5, 9, 0.4, 9, j)
        assert mask.sum() == 18
        for a in (block.normal_n, block.shear_x_n, block.shear_y_n):
            assert np.all(a[:, mask] == 0.0)
            assert np.all(a[:, ~mask] != 0.0)
        assert block.normal_n.sum() > 0.3, "the live taxels still feel the 2 N grip"


def test_wrong_vision_material_and_its_validation(ros):
    sim, peer, cmd, got = start_lockstep(ros)
    bad = sim.set_parameters([Parameter("fault.percept_material", value="unobtainium")])
    assert not bad[0].successful and "unknown material" in bad[0].reason
    assert sim.set_parameters([Parameter("fault.percept_material", value="suede")])[0].successful
    sim._reset(sim.world.spec)
    assert ros.spin_until(lambda: len(got["percept"]) >= 2)
    assert got["percept"][-1].material == "suede" and got["percept"][0].material == "plastic"


def test_afferent_node_silences_fa1_and_delays_the_stream(ros):
    from dexgrip_ros.afferent_node import AfferentNode
    from dexgrip_ros.core.sensing import TaxelBlock

    aff = ros.add(AfferentNode(context=ros.context, parameter_overrides=[
        Parameter("fault.silence", value="FA_I"),
        Parameter("fault.spike_latency_ticks", value=2)]))
    bad = aff.set_parameters([Parameter("fault.silence", value="FA_I,XX")])
    assert not bad[0].successful and "XX" in bad[0].reason
    peer = ros.add(Node("peer", context=ros.context))
    pub = peer.create_publisher(TaxelArray, topics.taxels("thumb"), topics.STREAM_QOS)
    spikes: list = []
    peer.create_subscription(AfferentSpikes, topics.spikes("thumb"), spikes.append,
                             topics.STREAM_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    T = 10
    for k in range(8):                       # a pressing, vibrating contact: FA-I fires
        t = (np.arange(T) + k * T) * 1e-3
        n = np.broadcast_to((0.2 * (1 + np.sin(2 * np.pi * 8 * t)))[:, None, None],
                            (T, 5, 9)).astype(np.float32).copy()
        pub.publish(taxels_to_msg(TaxelBlock("thumb", k, k * T * 1e-3, 1e-3, 1e-3, n, 0.3 * n,
                                             np.zeros_like(n))))
        assert ros.spin_until(lambda k=k: len(spikes) == k + 1)
    cls = [from_field(m.unit_class, np.uint8) for m in spikes]
    units = [from_field(m.spike_unit, np.uint32) for m in spikes]
    assert len(units[0]) == len(units[1]) == 0, "2 ticks late: nothing in the first two"
    assert sum(len(u) for u in units) > 20
    assert all(not np.any(c[u] == 0) for c, u in zip(cls, units, strict=True)), "FA-I silent"


def test_controller_constants_are_parameters_for_the_next_goal(ros):
    from dataclasses import fields

    from dexgrip_ros.control.phase import PhaseParams
    from dexgrip_ros.controller_node import ControllerNode

    node = ros.add(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter("phase.k_ann", value=0.25)]))
    names = {f.name for f in fields(PhaseParams)}
    declared = {n.split(".", 1)[1] for n in node._parameters if n.startswith("phase.")}
    assert declared and declared <= names and {"k_mec", "slip_threshold", "probe_ticks"} <= declared
    assert node._make_controller().params.k_ann == 0.25
    bad = node.set_parameters([Parameter("phase.k_mec", value=1.5)])
    assert not bad[0].successful and "k_mec" in bad[0].reason
    assert node.set_parameters([Parameter("phase.slip_threshold", value=0.45)])[0].successful
    p = node._make_controller().params
    assert p.slip_threshold == 0.45 and p.k_mec == PhaseParams().k_mec
