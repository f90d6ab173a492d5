"""sim_node → afferent_node across processes, driven in lockstep by this process."""

import numpy as np
from dexgrip_interfaces.msg import AfferentSpikes

from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.lockstep import LockstepClient, spike_stream, taxel_stream
from dexgrip_ros.msgconv import from_field

TICKS = 40  # 0.4 s of sim time at 10 steps per tick


def test_lockstep_press_produces_spikes(graph):
    graph.start("dexgrip_ros.sim_node", "--ros-args", "-p", "lockstep:=true",
                "-p", "rows:=3", "-p", "cols:=19", "-p", "object.material:=suede")
    aff = graph.start("dexgrip_ros.afferent_node", "--ros-args", "-p", "seed:=1")
    # The simulator and the afferent node matched each other and us, both ways,
    # before tick 0 (the client's readiness probe).
    client = LockstepClient(graph.node, graph.executor)
    client.wait_ready(timeout=60)
    for k in range(TICKS):
        grip = min(k / 10, 1.0) * 3.0   # ramp to 3 N over 0.1 s, then hold
        client.step(GripCommand(grip_force_n=grip))
    taxels = client.received[taxel_stream("thumb")]
    spikes = client.received[spike_stream("thumb")]
    assert len(spikes) == TICKS, aff.output()
    assert [m.tick for m in taxels] == list(range(TICKS))
    normal = np.stack([from_field(m.normal_n, np.float32) for m in taxels])
    assert normal[-1].sum() / 10 > 1.0, "the pad carries the grip"
    classes = from_field(spikes[0].unit_class, np.uint8)
    counts = np.zeros(4, int)
    for m in spikes:
        np.add.at(counts, classes[from_field(m.spike_unit, np.uint32)], 1)
    assert counts[AfferentSpikes.FA_I] > 0 and counts[AfferentSpikes.SA_I] > 0, counts
