"""afferent_node in-process: spikes out of taxel streams, bad input dropped, resets."""

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from dexgrip_ros import topics
from dexgrip_ros.afferent_node import AfferentNode
from dexgrip_ros.errors import UserError
from dexgrip_ros.msgconv import from_field, to_field

ROWS, COLS, N = 3, 19, 10  # 10 samples of 1 ms per message


def taxel_msg(k, normal, digit="thumb", rows=ROWS, cols=COLS, t=None):
    t = k * N * 1e-3 if t is None else t
    msg = TaxelArray(digit=digit, rows=rows, cols=cols, pitch_m=1e-3, sample_period_s=1e-3,
                     num_samples=N)
    msg.header.stamp = Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
    shape = (N, rows, cols)
    msg.normal_n = to_field(np.broadcast_to(normal, shape), np.float32)
    msg.shear_x_n = to_field(np.zeros(shape), np.float32)
    msg.shear_y_n = to_field(np.zeros(shape), np.float32)
    return msg


@pytest.fixture
def graph(ros):
    node = ros.add(AfferentNode(context=ros.context,
                                parameter_overrides=[Parameter("seed", value=3)]))
    peer = ros.add(Node("peer", context=ros.context))
    pub = peer.create_publisher(TaxelArray, topics.taxels("thumb"), topics.STREAM_QOS)
    got = []
    peer.create_subscription(AfferentSpikes, topics.spikes("thumb"), got.append,
                             topics.STREAM_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0
                          and peer.count_publishers(topics.spikes("thumb")) > 0)
    return node, peer, pub, got


def ramp(k, n_msgs):
    # Press: 20 ms at rest, a 100 ms ramp to 1 N per taxel (10 N/s), then hold.
    t = (k * N + np.arange(N)) * 1e-3
    return (np.clip((t - 0.02) / 0.1, 0.0, 1.0) * 1.0)[:, None, None]


def test_spikes_follow_a_press(ros, graph):
    node, _, pub, got = graph
    n_msgs = 30
    for k in range(n_msgs):
        pub.publish(taxel_msg(k, ramp(k, n_msgs)))
    assert ros.spin_until(lambda: len(got) == n_msgs, timeout=15)
    msg = got[5]
    assert msg.digit == "thumb" and msg.num_bins == N and abs(msg.bin_width_s - 1e-3) < 1e-12
    classes = from_field(msg.unit_class, np.uint8)
    assert {0, 1, 2, 3} <= set(classes.tolist())
    spikes_per_class = np.zeros(4, int)
    for m in got:
        units = from_field(m.spike_unit, np.uint32)
        bins = from_field(m.spike_bin, np.uint32)
        assert np.all(bins < m.num_bins) and np.all(units < classes.size)
        np.add.at(spikes_per_class, classes[units], 1)
    assert spikes_per_class[AfferentSpikes.FA_I] > 0   # the ramp
    assert spikes_per_class[AfferentSpikes.SA_I] > 0   # the sustained press
    assert node.rejected == 0


def test_bad_messages_dropped_and_stream_continues(ros, graph):
    node, _, pub, got = graph
    pub.publish(taxel_msg(0, 0.02))
    pub.publish(taxel_msg(1, 0.02))
    nan = taxel_msg(2, 0.02)
    nan.normal_n[4] = float("nan")
    short = taxel_msg(2, 0.02)
    short.shear_x_n = short.shear_x_n[:-1]
    negative = taxel_msg(2, -0.5)
    backwards = taxel_msg(0, 0.02)
    regrid = taxel_msg(2, 0.02, rows=5, cols=5)
    for bad in (nan, short, negative, backwards, regrid):
        pub.publish(bad)
    pub.publish(taxel_msg(2, 0.02))  # the stream goes on where it was
    assert ros.spin_until(lambda: len(got) == 3 and node.rejected == 5, timeout=15)
    assert got[-1].header.stamp.nanosec == 20_000_000


def test_scene_reset_restarts_the_stream(ros, graph):
    node, peer, pub, got = graph
    reset = peer.create_publisher(Header, topics.SCENE_RESET, topics.LATCHED_QOS)
    for k in range(3):
        pub.publish(taxel_msg(k, 0.03))
    assert ros.spin_until(lambda: len(got) == 3)
    reset.publish(Header())
    assert ros.spin_until(lambda: not node.populations)
    pub.publish(taxel_msg(0, 0.03))  # time starts again at 0: accepted after the reset
    assert ros.spin_until(lambda: len(got) == 4)
    assert node.rejected == 0


def test_parameters_validated(ros):
    with pytest.raises(UserError, match="FA_I.gain"):
        AfferentNode(context=ros.context, parameter_overrides=[Parameter("FA_I.gain", value=-1.0)])
    node = ros.add(AfferentNode(context=ros.context))
    res = node.set_parameters([Parameter("SA_I.threshold", value=float("nan"))])[0]
    assert not res.successful
    assert node.set_parameters([Parameter("SA_I.threshold", value=0.1)])[0].successful
    assert node.params.sa_i.threshold == 0.1


def test_lost_messages_are_counted_from_tick_jumps_and_reset_with_the_scene(ros, graph):
    node, peer, pub, got = graph
    for k in (0, 1, 2, 5, 6, 9):
        msg = taxel_msg(k, 0.0)
        msg.tick = k
        pub.publish(msg)
    assert ros.spin_until(lambda: len(got) == 6)
    assert node.lost == {"thumb": 4, "finger": 0}       # ticks 3, 4, 7, 8 never came
    reset = peer.create_publisher(Header, topics.SCENE_RESET, topics.LATCHED_QOS)
    reset.publish(Header())
    assert ros.spin_until(lambda: node.lost["thumb"] == 0)
    msg = taxel_msg(0, 0.0)
    msg.tick = 40                                        # a new scene starts anywhere
    pub.publish(msg)
    assert ros.spin_until(lambda: len(got) == 7)
    assert node.lost["thumb"] == 0


@pytest.mark.parametrize("field, value", [
    ("sample_period_s", 1e-8),          # grew the node's RSS to 5 GB before
    ("sample_period_s", 9e-3),          # FA-II band edge above the Nyquist frequency
    ("sample_period_s", float("nan")),
    ("pitch_m", 5.0),
    ("pitch_m", float("nan")),
])
def test_a_hostile_first_message_cannot_define_the_population(ros, graph, field, value):
    """issue 12: the first message of a digit was trusted to size and tune its population."""
    node, _, pub, got = graph
    bad = taxel_msg(0, 0.02)
    setattr(bad, field, value)
    pub.publish(bad)
    assert ros.spin_until(lambda: node.rejected == 1)
    assert not node.populations and not got
    pub.publish(taxel_msg(0, 0.02))                        # a valid stream still starts
    assert ros.spin_until(lambda: len(got) == 1)
    assert node.populations["thumb"].dt == 1e-3


def test_an_unbounded_grid_is_refused_before_anything_is_allocated(ros, graph):
    """rows 1, cols 10^7 left the node silent for minutes (issue 12)."""
    node, _, pub, got = graph
    msg = taxel_msg(0, 0.0, rows=1, cols=1)
    msg.cols = 10_000_000
    pub.publish(msg)
    assert ros.spin_until(lambda: node.rejected == 1, timeout=5)
    pub.publish(taxel_msg(0, 0.02))
    assert ros.spin_until(lambda: len(got) == 1)


def test_a_rejected_first_message_leaves_no_population_behind(ros, graph):
    """A first message that fails the model's checks must not fix pitch or period."""
    node, _, pub, got = graph
    bad = taxel_msg(0, -1.0)            # negative normal force: rejected by the model
    bad.pitch_m = 2e-3
    pub.publish(bad)
    assert ros.spin_until(lambda: node.rejected == 1)
    assert not node.populations
    pub.publish(taxel_msg(0, 0.02))     # 1 mm pitch: a valid stream starts
    assert ros.spin_until(lambda: len(got) == 1)
    assert node.populations["thumb"].pitch_m == 1e-3 and node.rejected == 1
