"""sim_node → afferent_node across processes, driven in lockstep by this process."""

import numpy as np
from dexgrip_interfaces.msg import AfferentSpikes, GripCommand, TaxelArray

from dexgrip_ros import topics
from dexgrip_ros.msgconv import from_field

TICKS = 40  # 0.4 s of sim time at 10 steps per tick


def test_lockstep_press_produces_spikes(graph):
    graph.start("dexgrip_ros.sim_node", "--ros-args", "-p", "lockstep:=true",
                "-p", "rows:=3", "-p", "cols:=19", "-p", "object.material:=suede")
    aff = graph.start("dexgrip_ros.afferent_node", "--ros-args", "-p", "seed:=1")
    node = graph.node
    taxels, spikes = [], []
    node.create_subscription(TaxelArray, topics.taxels("thumb"), taxels.append,
                             topics.STREAM_QOS)
    node.create_subscription(AfferentSpikes, topics.spikes("thumb"), spikes.append,
                             topics.STREAM_QOS)
    cmd = node.create_publisher(GripCommand, topics.GRIP_COMMAND, topics.COMMAND_QOS)
    # The simulator and the afferent node are both up and matched before tick 0.
    assert graph.spin_until(lambda: cmd.get_subscription_count() > 0
                            and node.count_publishers(topics.spikes("thumb")) > 0
                            and node.count_subscribers(topics.taxels("thumb")) >= 2,
                            timeout=30)
    graph.spin_until(lambda: False, timeout=1.0)  # let matching finish in both directions
    for k in range(TICKS):
        grip = min(k / 10, 1.0) * 3.0   # ramp to 3 N over 0.1 s, then hold
        cmd.publish(GripCommand(tick=k, grip_force_n=grip))
        assert graph.spin_until(lambda k=k: len(taxels) > k, timeout=20), f"tick {k} missing"
    assert graph.spin_until(lambda: len(spikes) >= TICKS, timeout=20), (len(spikes), aff.output())
    assert [m.tick for m in taxels] == list(range(TICKS))
    normal = np.stack([from_field(m.normal_n, np.float32) for m in taxels])
    assert normal[-1].sum() / 10 > 1.0, "the pad carries the grip"
    classes = from_field(spikes[0].unit_class, np.uint8)
    counts = np.zeros(4, int)
    for m in spikes:
        np.add.at(counts, classes[from_field(m.spike_unit, np.uint32)], 1)
    assert counts[AfferentSpikes.FA_I] > 0 and counts[AfferentSpikes.SA_I] > 0, counts
