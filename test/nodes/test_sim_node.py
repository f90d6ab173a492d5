"""sim_node in-process: lockstep handshake, streams with known values, ground truth,
reset_scene, bad input."""

import math

import numpy as np
import pytest
from dexgrip_interfaces.msg import (
    GripCommand,
    ObjectGroundTruth,
    ObjectPercept,
    TaxelArray,
    TaxelGroundTruth,
)
from dexgrip_interfaces.srv import ResetScene
from geometry_msgs.msg import WrenchStamped
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from dexgrip_ros import topics
from dexgrip_ros.core.objects import DEFAULT_SIZE_M
from dexgrip_ros.errors import UserError
from dexgrip_ros.msgconv import (
    from_field,
    object_truth_from_msg,
    seconds,
    taxel_truth_from_msg,
    taxels_from_msg,
    wrench_from_msg,
)
from dexgrip_ros.sim_node import SimNode

N = 10  # samples per tick


def start_lockstep(ros, rows=3, cols=19):
    sim = ros.add(SimNode(context=ros.context, parameter_overrides=[
        Parameter("lockstep", value=True), Parameter("samples_per_tick", value=N),
        Parameter("rows", value=rows), Parameter("cols", value=cols)]))
    # the scorer: it may read ground truth (topics.GROUND_TRUTH_READERS)
    peer = ros.add(Node("controller", context=ros.context))
    got = {"thumb": [], "finger": [], "object": [], "wrench": [], "percept": [], "reset": []}
    for d in topics.DIGITS:
        got[f"truth_{d}"], got[f"wrench_{d}"] = [], []
        peer.create_subscription(TaxelArray, topics.taxels(d), got[d].append, topics.STREAM_QOS)
        peer.create_subscription(TaxelGroundTruth, topics.taxel_truth(d), got[f"truth_{d}"].append,
                                 topics.STREAM_QOS)
        peer.create_subscription(WrenchStamped, topics.wrench(d), got[f"wrench_{d}"].append,
                                 topics.STREAM_QOS)
    got["wrench"] = got["wrench_thumb"]
    peer.create_subscription(ObjectGroundTruth, topics.OBJECT_TRUTH, got["object"].append,
                             topics.STREAM_QOS)
    peer.create_subscription(ObjectPercept, topics.PERCEPT, got["percept"].append,
                             topics.LATCHED_QOS)
    peer.create_subscription(Header, topics.SCENE_RESET, got["reset"].append,
                             topics.LATCHED_QOS)
    cmd = peer.create_publisher(GripCommand, topics.GRIP_COMMAND, topics.COMMAND_QOS)
    assert ros.spin_until(lambda: cmd.get_subscription_count() > 0 and got["percept"]
                          and got["reset"])
    return sim, peer, cmd, got


@pytest.fixture
def lockstep(ros):
    return start_lockstep(ros)


def command(tick, grip=0.0, load=0.0):
    return GripCommand(tick=tick, grip_force_n=grip, load_force_thumb_n=load,
                       load_force_finger_n=load)


def test_lockstep_advances_only_on_answers(ros, lockstep):
    sim, _, cmd, got = lockstep
    ros.spin_until(lambda: False, timeout=0.3)
    assert got["thumb"] == [], "no tick may run before the controller's first command"
    for k in range(30):
        cmd.publish(command(k, grip=2.0))
        assert ros.spin_until(lambda k=k: len(got["thumb"]) == k + 1 == len(got["finger"]))
    msgs = got["thumb"]
    assert [m.tick for m in msgs] == list(range(30))
    stamps = [seconds(m.header.stamp) for m in msgs]
    assert np.allclose(np.diff(stamps), N * 1e-3)
    last = msgs[-1]
    assert (last.rows, last.cols, last.num_samples) == (3, 19, N)
    normal = from_field(last.normal_n, np.float32).reshape(N, 3, 19)
    assert ros.spin_until(lambda: len(got["truth_thumb"]) == 30 and len(got["object"]) == 30)
    truth = got["truth_thumb"][-1]
    assert (truth.tick, truth.header.stamp) == (last.tick, last.header.stamp)
    assert (truth.rows, truth.cols, truth.num_samples) == (3, 19, N)
    contact = from_field(truth.contact, np.uint8).reshape(N, 3, 19)
    assert normal.sum(axis=(1, 2))[-1] > 0.5, "a 2 N grip presses the pad after 0.3 s"
    assert contact[-1].any()
    assert np.all(normal[:, contact[-1] == 0] < 5e-3), "free taxels read only sensor noise"
    assert np.all(normal >= -5e-3)
    assert [m.tick for m in got["object"]] == list(range(30)) and got["wrench"]
    percept = got["percept"][0]
    assert percept.material == "plastic" and math.isclose(percept.size_m.y, 0.04)


def test_out_of_turn_and_bad_commands_do_not_advance(ros, lockstep):
    sim, _, cmd, got = lockstep
    cmd.publish(command(5))                      # wrong tick
    bad = command(0)
    bad.grip_force_n = float("nan")
    cmd.publish(bad)                             # NaN
    ros.spin_until(lambda: sim.rejected_commands == 1, timeout=5)
    ros.spin_until(lambda: False, timeout=0.2)
    assert got["thumb"] == [] and sim.tick == 0 and sim.rejected_commands == 1
    cmd.publish(command(0))
    assert ros.spin_until(lambda: len(got["thumb"]) == 1)


def test_reset_scene_validates_specs(ros, lockstep):
    sim, peer, cmd, got = lockstep
    client = peer.create_client(ResetScene, topics.RESET_SCENE_SRV)
    req = ResetScene.Request(seed=4)
    spec = req.spec
    spec.material, spec.visual_id, spec.mass_kg = "suede", "brown_box", 0.3
    spec.size_m.x, spec.size_m.y, spec.size_m.z = 0.05, 0.04, 0.06
    for k in range(3):
        cmd.publish(command(k, grip=1.0))
    assert ros.spin_until(lambda: len(got["thumb"]) == 3)
    res = ros.call(client, req)
    assert res.success, res.message
    ok = ros.spin_until(lambda: len(got["reset"]) >= 2 and len(got["percept"]) >= 2)
    assert ok, (len(got["reset"]), len(got["percept"]), [p.visual_id for p in got["percept"]])
    assert got["percept"][-1].visual_id == "brown_box" and sim.tick == 0
    cmd.publish(command(0))
    assert ros.spin_until(lambda: len(got["thumb"]) == 4) and got["thumb"][-1].tick == 0

    for field, value in (("material", "unobtainium"), ("mass_kg", -1.0), ("mu_override", 5.0),
                         ("mass_kg", float("nan"))):
        bad = ResetScene.Request()
        bad.spec.material, bad.spec.mass_kg = "suede", 0.2
        bad.spec.size_m.x, bad.spec.size_m.y, bad.spec.size_m.z = 0.05, 0.04, 0.06
        setattr(bad.spec, field, value)
        res = ros.call(client, bad)
        assert not res.success and res.message, field
    assert sim.world.spec.visual_id == "brown_box"   # the scene is untouched


def test_bad_parameters_refuse_to_start(ros):
    with pytest.raises(UserError, match="unknown material"):
        SimNode(context=ros.context,
                parameter_overrides=[Parameter("object.material", value="unobtainium")])
    with pytest.raises(UserError):
        SimNode(context=ros.context, parameter_overrides=[
            Parameter("rows", value=29), Parameter("cols", value=29),
            Parameter("pitch_m", value=4e-3)])  # grid larger than the pad


def test_free_running_publishes_without_a_controller(ros):
    ros.add(SimNode(context=ros.context, parameter_overrides=[
        Parameter("real_time_factor", value=0.0), Parameter("rows", value=3),
        Parameter("cols", value=19)]))
    peer = ros.add(Node("listener", context=ros.context))
    got = []
    peer.create_subscription(TaxelArray, topics.taxels("finger"), got.append, topics.STREAM_QOS)
    assert ros.spin_until(lambda: len(got) >= 20, timeout=20)
    ticks = [m.tick for m in got]
    assert ticks == sorted(ticks) and len(set(ticks)) == len(ticks)


def test_look_alike_object_with_other_friction(ros, lockstep):
    sim, peer, cmd, got = lockstep
    client = peer.create_client(ResetScene, topics.RESET_SCENE_SRV)
    req = ResetScene.Request()
    s = req.spec
    s.material, s.visual_id, s.mass_kg, s.mu_override = "wood", "pine_block", 0.2, 0.25
    s.size_m.x, s.size_m.y, s.size_m.z = 0.05, 0.04, 0.08
    assert ros.call(client, req).success
    assert ros.spin_until(lambda: got["percept"] and got["percept"][-1].visual_id == "pine_block")
    assert got["percept"][-1].material == "wood"            # vision sees wood ...
    faces = sim.world.spec.face_materials
    assert faces["thumb"].mu_static == 0.25                 # ... the fingers feel 0.25
    assert sim.materials["wood"].mu_static != 0.25


def test_sensor_noise_reaches_the_skin(ros):
    sim = SimNode(context=ros.context, parameter_overrides=[Parameter("sensor_noise_n",
                                                                      value=2e-4)])
    try:
        assert sim.world.skin_cfg.noise_n == 2e-4
    finally:
        sim.destroy_node()


def test_samples_per_tick_range_enforced(ros):
    with pytest.raises(InvalidParameterValueException,
                       match="samples_per_tick out of range. Min: 1, Max: 1000, value: 0"):
        SimNode(context=ros.context, parameter_overrides=[Parameter("samples_per_tick", value=0)])


def run_ticks(ros, cmd, got, ticks, grip, load):
    start = len(got["thumb"])
    for k in range(start, start + ticks):
        cmd.publish(command(k, grip=grip, load=load))
        assert ros.spin_until(lambda k=k: len(got["thumb"]) == len(got["finger"]) == k + 1)
    end = start + ticks
    assert ros.spin_until(lambda: len(got["object"]) == end and all(
        len(got[f"{kind}_{d}"]) == end for kind in ("truth", "wrench") for d in topics.DIGITS))
    last = {d: taxels_from_msg(got[d][-1]) for d in topics.DIGITS}
    truth = {d: [taxel_truth_from_msg(m) for m in got[f"truth_{d}"][start:]]
             for d in topics.DIGITS}
    wrench = {d: wrench_from_msg(got[f"wrench_{d}"][-1]) for d in topics.DIGITS}
    objects = [object_truth_from_msg(m) for m in got["object"][start:]]
    return last, truth, wrench, objects


def test_press_load_lift_and_slip_give_known_values(ros):
    """Known commands, known answers: taxel sums = contact wrench = the commanded forces,
    shear along the pad's x axis (up the face) with the signs of docs/SIM.md's frame,
    the object's height from its pose, slip in the ground truth when the grip gives way.

    Full 19 x 19 pads, so the taxels cover the whole contact and sum to its force.
    """
    sim, _, cmd, got = start_lockstep(ros, rows=19, cols=19)
    spec = sim.world.spec
    assert spec.size_m == DEFAULT_SIZE_M and spec.material.mu_static == 0.6
    half = spec.size_m[2] / 2

    # 1. a 3 N press, no load: normal = grip, no shear, the object rests on the table
    last, truth, wrench, objects = run_ticks(ros, cmd, got, 30, grip=3.0, load=0.0)
    for d, side in (("thumb", -1.0), ("finger", 1.0)):
        b = last[d]
        assert b.normal_n[-1].sum() == pytest.approx(3.0, rel=0.01), d
        assert abs(b.shear_x_n[-1].sum()) < 0.01 and abs(b.shear_y_n[-1].sum()) < 0.01, d
        # the object pushes each pad outwards along the grip axis: thumb -y, finger +y
        assert wrench[d].force == pytest.approx([0.0, side * 3.0, 0.0], abs=0.01), d
        assert truth[d][-1].normal_n[-1] == pytest.approx(3.0, rel=0.01)
        assert truth[d][-1].slip_share[-1] == 0.0
    z_rest = objects[-1].pose.position[2]
    assert z_rest == pytest.approx(half, abs=1e-4)
    assert objects[-1].table_contact and objects[-1].table_normal_n == pytest.approx(
        spec.weight_n, rel=0.01)
    assert objects[-1].mass_kg == pytest.approx(spec.mass)
    assert objects[-1].mu_static == {"thumb": 0.6, "finger": 0.6}

    # 2. 0.5 N of load on each digit, the object still on the table: the object's friction
    # on each pad points down the face, i.e. along -x of the taxel frame (x = up the face)
    last, truth, wrench, objects = run_ticks(ros, cmd, got, 20, grip=3.0, load=0.5)
    for d in topics.DIGITS:
        b = last[d]
        shear_x, shear_y = b.shear_x_n[-1].sum(), b.shear_y_n[-1].sum()
        assert shear_x == pytest.approx(-0.5, abs=0.02), (d, shear_x, shear_y)
        assert abs(shear_y) < 0.01, (d, shear_x, shear_y)
        f = wrench[d].force
        # the wrench is the taxels' total force: vertical = shear x, grip axis = normal
        assert f[2] == pytest.approx(shear_x, abs=0.01) and abs(f[0]) < 0.01
        assert abs(f[1]) == pytest.approx(b.normal_n[-1].sum(), rel=0.01)
        assert truth[d][-1].tangential_n[-1] == pytest.approx([shear_x, shear_y], abs=0.01)
    assert objects[-1].table_contact
    assert objects[-1].table_normal_n == pytest.approx(spec.weight_n - 1.0, abs=0.02)

    # 3. 1.5 N each: more than half the weight, the object rises off the table
    last, truth, wrench, objects = run_ticks(ros, cmd, got, 20, grip=3.0, load=1.5)
    z = np.array([o.pose.position[2] for o in objects])
    assert z[-1] > z_rest + 5e-3 and np.all(np.diff(z) > -1e-5), z
    assert not objects[-1].table_contact and objects[-1].table_normal_n == 0.0
    for d in topics.DIGITS:      # carried: each pad holds half the weight
        assert wrench[d].force[2] == pytest.approx(-spec.weight_n / 2, rel=0.02)

    # 4. the grip gives way under the load (0.8 N x mu 0.6 < 1.5 N): the pads slip
    last, truth, wrench, objects = run_ticks(ros, cmd, got, 3, grip=0.8, load=1.5)
    for d in topics.DIGITS:
        share = np.concatenate([t.slip_share for t in truth[d]])
        assert share.max() == 1.0, (d, share)
        for t in truth[d]:       # the share is the flags' count
            n_contact = t.contact.sum(axis=(1, 2))
            n_slip = (t.slipping & t.contact).sum(axis=(1, 2))
            assert np.allclose(t.slip_share, n_slip / np.maximum(n_contact, 1), atol=1e-6)
        assert truth[d][-1].slipping[-1].sum() == truth[d][-1].contact[-1].sum() > 20


def test_the_reset_seed_fixes_the_vision_noise_too(ros):
    """Two resets with one seed give one percept, whatever ran before (the README's claim)."""
    sim = ros.add(SimNode(context=ros.context, parameter_overrides=[
        Parameter("lockstep", value=True), Parameter("rows", value=3),
        Parameter("cols", value=5), Parameter("percept.size_noise_m", value=0.005)]))
    peer = ros.add(Node("vision_reader", context=ros.context))
    percepts: list = []
    peer.create_subscription(ObjectPercept, topics.PERCEPT, percepts.append, topics.LATCHED_QOS)
    client = peer.create_client(ResetScene, topics.RESET_SCENE_SRV)
    req = ResetScene.Request(seed=11)
    s = req.spec
    s.material, s.mass_kg = "wood", 0.2
    s.size_m.x, s.size_m.y, s.size_m.z = 0.05, 0.04, 0.08
    sizes = []
    for other_seed in (3, 11, 7):
        assert ros.call(client, ResetScene.Request(seed=other_seed, spec=s)).success  # noise used
        ros.spin_until(lambda: False, 0.2)
        before = len(percepts)
        assert ros.call(client, req).success
        assert ros.spin_until(lambda b=before: len(percepts) > b)
        p = percepts[-1].size_m
        sizes.append((p.x, p.y, p.z))
    assert sizes[0] == sizes[1] == sizes[2]
    assert sizes[0] != (0.05, 0.04, 0.08)            # the noise is on
    assert sim.tick == 0
