"""sim_node against hostile grip commands and scene resets: alive, bounded, right afterwards.

After each hostile stream a valid reset and a fixed lockstep command sequence
must give the same taxel forces as before the stream.
"""

from __future__ import annotations

import numpy as np
from dexgrip_interfaces.msg import GripCommand, TaxelArray
from dexgrip_interfaces.srv import ResetScene
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosfuzz import Fuzzer, rss_mb

from dexgrip_ros import topics
from dexgrip_ros.msgconv import from_field
from dexgrip_ros.sim_node import SimNode

TICKS = 25


def valid_reset() -> ResetScene.Request:
    req = ResetScene.Request(seed=1)
    s = req.spec
    s.material, s.mass_kg, s.visual_id = "wood", 0.2, "block"
    s.size_m.x, s.size_m.y, s.size_m.z = 0.05, 0.04, 0.08
    return req


def grip(tick: int) -> GripCommand:
    return GripCommand(tick=tick, grip_force_n=min(3.0, 0.2 * tick), load_force_thumb_n=0.1,
                       load_force_finger_n=0.1)


def test_hostile_commands_and_resets_leave_the_simulator_alive_bounded_and_right(ros, fuzz_n):
    sim = ros.add(SimNode(context=ros.context, parameter_overrides=[
        Parameter("lockstep", value=True), Parameter("rows", value=5),
        Parameter("cols", value=9)]))
    peer = ros.add(Node("fuzz_controller", context=ros.context))
    got: list = []
    peer.create_subscription(TaxelArray, topics.taxels("thumb"), got.append, topics.STREAM_QOS)
    cmd = peer.create_publisher(GripCommand, topics.GRIP_COMMAND, topics.COMMAND_QOS)
    reset = peer.create_client(ResetScene, topics.RESET_SCENE_SRV)
    assert ros.spin_until(lambda: cmd.get_subscription_count() > 0)

    def lift() -> np.ndarray:
        res = ros.call(reset, valid_reset(), resend_s=None)
        assert res.success, res.message
        start = len(got)
        for k in range(TICKS):
            cmd.publish(grip(k))
            assert ros.spin_until(lambda k=k: len(got) >= start + k + 1, 10.0), f"tick {k}"
        return np.stack([from_field(m.normal_n, np.float32) for m in got[start:]]
                        + [from_field(m.shear_x_n, np.float32) for m in got[start:]])

    reference = lift()
    assert reference.max() > 0.0                     # the digits do touch the object
    fuzzer = Fuzzer(seed=3, max_len=1000)
    # Memory: the DDS histories of the command topic and of the service (requests and
    # responses) keep payload buffers at the largest sample each slot held; fill them
    # first with the largest requests (strings of 10^6 characters), so what grows
    # afterwards is what the node keeps.
    for _ in range(30):
        cmd.publish(fuzzer.largest(grip(0)))
        future = reset.call_async(fuzzer.largest(valid_reset()))
        assert ros.spin_until(future.done, 10.0)
    rss0 = None
    resets_ok = 0
    for i, (c, r) in enumerate(zip(fuzzer.stream(grip(0), fuzz_n),
                                   fuzzer.stream(valid_reset(), fuzz_n), strict=True)):
        if i == min(fuzz_n // 2, 200):       # Bullet's and DDS's pools have settled
            rss0 = rss_mb()
        cmd.publish(c)
        ros.spin_until(lambda: False, 0.0)
        future = reset.call_async(r)
        assert ros.spin_until(future.done, 10.0), f"reset {i} unanswered"
        resets_ok += future.result().success
    assert sim.rejected_commands > 0 and resets_ok < fuzz_n     # the checks did fire
    np.testing.assert_array_equal(lift(), reference)
    grown = rss_mb() - rss0
    print(f"sim_node fuzz: {fuzz_n} resets, RSS grew {grown:.2f} MB")
    assert grown < 20.0, f"RSS grew {grown:.1f} MB over {fuzz_n} hostile resets"
