"""Run-time parameter changes take effect or are refused with a reason; use_sim_time."""

from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from dexgrip_ros import topics
from dexgrip_ros.afferent_node import AfferentNode
from dexgrip_ros.memory_node import MemoryNode
from dexgrip_ros.msgconv import seconds
from dexgrip_ros.sim_node import SimNode

SMALL = [Parameter("rows", value=3), Parameter("cols", value=19)]


def test_start_only_parameters_are_refused_with_the_reason(ros):
    sim = ros.add(SimNode(context=ros.context,
                          parameter_overrides=[*SMALL, Parameter("lockstep", value=True)]))
    for name, value in (("object.mass_kg", 0.5), ("object.material", "wood"), ("seed", 3)):
        res = sim.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful and "read-only" in res.reason, (name, res.reason)
        desc = sim.describe_parameter(name)
        assert "applies at start only" in desc.description and "sim/reset_scene" in \
            desc.description
    res = sim.set_parameters([Parameter("real_time_factor", value=2.0)])[0]
    assert not res.successful and "lockstep" in res.reason
    assert sim.get_parameter("real_time_factor").value == 1.0
    assert sim.set_parameters([Parameter("lockstep_warn_s", value=5.0)])[0].successful


def test_changes_that_apply_later_say_when_and_take_effect(ros, tmp_path):
    aff = ros.add(AfferentNode(context=ros.context))
    assert "next sim/scene_reset" in aff.describe_parameter("SA_I.gain").description
    sa_i = AfferentSpikes.SA_I
    gain = aff.params.by_code(sa_i).gain
    assert aff.set_parameters([Parameter("SA_I.gain", value=2.0 * gain)])[0].successful
    assert aff.params.by_code(sa_i).gain == 2.0 * gain   # used by the next populations
    mem = ros.add(MemoryNode(context=ros.context, parameter_overrides=[
        Parameter("database", value=str(tmp_path / "m.sqlite3"))]))
    assert mem.set_parameters([Parameter("memory_weight", value=0.95)])[0].successful
    assert mem.store.memory_weight == 0.95


def test_use_sim_time_nodes_follow_clock_and_sim_node_keeps_its_own_pace(ros):
    sim_time = [Parameter("use_sim_time", value=True)]
    ros.add(SimNode(context=ros.context, parameter_overrides=[
        *SMALL, *sim_time, Parameter("real_time_factor", value=0.0)]))
    aff = ros.add(AfferentNode(context=ros.context, parameter_overrides=sim_time))
    peer = ros.add(Node("listener", context=ros.context))
    taxels, clock = [], []
    peer.create_subscription(TaxelArray, topics.taxels("thumb"), taxels.append,
                             topics.STREAM_QOS)
    peer.create_subscription(Clock, "/clock", clock.append, 10)
    # sim_node's free-running timer is on the steady clock: it ticks although its own
    # node clock (sim time) only advances when it publishes /clock
    assert ros.spin_until(lambda: len(taxels) >= 20, timeout=20)
    assert ros.spin_until(lambda: len(clock) >= 20, timeout=5)
    now = aff.get_clock().now().nanoseconds * 1e-9
    last = seconds(clock[-1].clock)
    assert aff.get_clock().ros_time_is_active
    assert 0.0 < now <= last + 1e-9 and now < 100.0   # sim time, not the wall clock
