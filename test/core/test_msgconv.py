"""msgconv: every message <-> core conversion round-trips field by field; bad input is
a one-line UserError."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from dexgrip_interfaces.msg import GripCommand as GripCommandMsg
from dexgrip_interfaces.msg import (
    ObjectGroundTruth,
    TaxelArray,
    TaxelGroundTruth,
)
from dexgrip_interfaces.msg import ObjectPercept as ObjectPerceptMsg
from geometry_msgs.msg import PoseStamped, WrenchStamped

from dexgrip_ros import msgconv as mc
from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.materials import Material, load_materials
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.core.sensing import (
    ObjectPercept,
    Pose,
    SpikeBlock,
    TaxelBlock,
    UnitTable,
    Wrench,
)
from dexgrip_ros.core.truth import ObjectTruth, TaxelTruth
from dexgrip_ros.errors import UserError
from dexgrip_ros.memory import LastObject, MaterialRecord

RNG = np.random.default_rng(7)
S, R, C = 4, 3, 5   # samples, rows, cols: all different, so a swapped axis shows


@pytest.mark.parametrize("t", [0.0, 1e-3, 2.5, 1797169337.038806728, 3.9999999999])
def test_time_roundtrip_to_the_nanosecond(t):
    stamp = mc.to_time(t)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert abs(mc.seconds(stamp) - t) < 1e-9 * max(1.0, t) + 1e-9


def test_rounding_up_to_a_full_second_carries():
    stamp = mc.to_time(4.9999999999)
    assert (stamp.sec, stamp.nanosec) == (5, 0)


def test_fields_roundtrip_through_a_message():
    msg = TaxelArray()
    values = np.linspace(-1, 1, 57, dtype=np.float32)
    msg.normal_n = mc.to_field(values, np.float32)
    assert np.array_equal(mc.from_field(msg.normal_n, np.float32), values)
    flags = TaxelGroundTruth()
    flags.contact = mc.to_field(values > 0, np.uint8)
    assert np.array_equal(mc.from_field(flags.contact, np.uint8), (values > 0).astype(np.uint8))


def taxel_block(**kw):
    f = {k: RNG.normal(0, 1, (S, R, C)).astype(np.float32)
         for k in ("normal_n", "shear_x_n", "shear_y_n")}
    f.update(digit="finger", tick=17, stamp=12.345678901, pitch_m=1.25e-3,
             sample_period_s=5e-4)
    f.update(kw)
    return TaxelBlock(**f)


def test_taxels_roundtrip_every_field():
    block = taxel_block()
    msg = mc.taxels_to_msg(block)
    assert (msg.digit, msg.tick, msg.rows, msg.cols, msg.num_samples) == ("finger", 17, R, C, S)
    assert (msg.pitch_m, msg.sample_period_s) == (1.25e-3, 5e-4)
    assert msg.header.frame_id == "finger_pad"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345678901)
    # row-major per sample: index = (sample * rows + row) * cols + col
    assert msg.shear_y_n[(2 * R + 1) * C + 3] == block.shear_y_n[2, 1, 3]
    back = mc.taxels_from_msg(msg)
    assert (back.digit, back.tick, back.pitch_m, back.sample_period_s) == ("finger", 17,
                                                                           1.25e-3, 5e-4)
    assert abs(back.stamp - 12.345678901) < 1e-9
    assert (back.samples, back.rows, back.cols) == (S, R, C)
    for k in ("normal_n", "shear_x_n", "shear_y_n"):
        got = getattr(back, k)
        assert got.dtype == np.float32 and np.array_equal(got, getattr(block, k)), k


@pytest.mark.parametrize("change, match", [
    (lambda m: setattr(m, "rows", 0), "samples x rows x cols"),
    (lambda m: setattr(m, "num_samples", 20000), "samples x rows x cols"),
    (lambda m: setattr(m, "cols", 65), "samples x rows x cols"),
    (lambda m: setattr(m, "shear_x_n", m.shear_x_n[:-1]), "shear_x_n has 59 values, expected 60"),
    (lambda m: m.normal_n.__setitem__(7, float("nan")), "normal_n must be finite"),
    (lambda m: m.shear_y_n.__setitem__(0, float("inf")), "shear_y_n must be finite"),
    (lambda m: setattr(m, "digit", "toe"), "digit must be one of thumb, finger"),
    (lambda m: setattr(m, "pitch_m", 0.0), "pitch_m must be > 0"),
    (lambda m: setattr(m, "sample_period_s", float("nan")), "sample_period_s must be finite"),
])
def test_bad_taxel_arrays_are_user_errors(change, match):
    msg = mc.taxels_to_msg(taxel_block())
    change(msg)
    with pytest.raises(UserError, match=match):
        mc.taxels_from_msg(msg)


def test_taxel_block_checks_shapes():
    with pytest.raises(UserError, match=r"shear_x_n has shape \(4, 3, 4\)"):
        taxel_block(shear_x_n=np.zeros((S, R, C - 1)))
    with pytest.raises(UserError, match="arrays must be \\(samples, rows, cols\\)"):
        taxel_block(normal_n=np.zeros((S, R * C)))


def taxel_truth(**kw):
    f = dict(digit="thumb", tick=3, stamp=0.031, sample_period_s=1e-3,
             contact=RNG.random((S, R, C)) > 0.3, slipping=RNG.random((S, R, C)) > 0.6,
             slip_share=np.array([0.0, 0.25, 0.5, 1.0]), normal_n=np.array([0.0, 1.5, 2.5, 3.0]),
             tangential_n=np.array([[0.0, 0.0], [0.4, -0.1], [0.8, 0.2], [1.2, -0.3]]))
    f.update(kw)
    return TaxelTruth(**f)


def test_taxel_truth_roundtrip_every_field():
    truth = taxel_truth()
    msg = mc.taxel_truth_to_msg(truth)
    assert (msg.digit, msg.tick, msg.rows, msg.cols, msg.num_samples) == ("thumb", 3, R, C, S)
    assert msg.sample_period_s == 1e-3 and msg.header.frame_id == "thumb_pad"
    assert list(msg.tangential_x_n) == [0.0, 0.4, 0.8, 1.2]
    assert list(msg.tangential_y_n) == [0.0, -0.1, 0.2, -0.3]
    back = mc.taxel_truth_from_msg(msg)
    assert (back.digit, back.tick, back.sample_period_s) == ("thumb", 3, 1e-3)
    assert abs(back.stamp - 0.031) < 1e-12
    assert back.contact.dtype == bool and np.array_equal(back.contact, truth.contact)
    assert np.array_equal(back.slipping, truth.slipping)
    assert np.array_equal(back.slip_share, truth.slip_share.astype(np.float32))
    assert np.array_equal(back.normal_n, truth.normal_n)
    assert np.array_equal(back.tangential_n, truth.tangential_n)


def test_bad_taxel_truth_is_a_user_error():
    msg = mc.taxel_truth_to_msg(taxel_truth())
    msg.slip_share = msg.slip_share[:-1]
    with pytest.raises(UserError, match="slip_share has 3 values, expected 4"):
        mc.taxel_truth_from_msg(msg)
    msg = mc.taxel_truth_to_msg(taxel_truth())
    msg.slipping[0] = 2
    with pytest.raises(UserError, match="slipping flags must be 0 or 1"):
        mc.taxel_truth_from_msg(msg)
    with pytest.raises(UserError, match="slip_share must lie in"):
        taxel_truth(slip_share=np.array([0.0, 0.5, 1.5, 0.0]))


def units():
    return UnitTable(np.array([0, 1, 2, 3, 0], np.uint8), np.arange(5, dtype=np.float32) * 1e-3,
                     -np.arange(5, dtype=np.float32) * 2e-3)


def test_spikes_roundtrip_every_field():
    table = units()
    block = SpikeBlock(unit_index=np.array([0, 4, 2, 2], np.int64),
                       bin_index=np.array([0, 0, 3, 9], np.int64), n_bins=10, n_units=5,
                       t0=1.25, dt=1e-3)
    msg = mc.spikes_to_msg("thumb", table, block)
    assert (msg.digit, msg.num_bins, msg.bin_width_s) == ("thumb", 10, 1e-3)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 250_000_000)
    assert list(msg.unit_class) == [0, 1, 2, 3, 0] and msg.FA_II == 2
    digit, table2, back = mc.spikes_from_msg(msg)
    assert digit == "thumb"
    for k in ("unit_class", "x_m", "y_m"):
        assert np.array_equal(getattr(table2, k), getattr(table, k)), k
    assert np.array_equal(back.unit_index, block.unit_index)
    assert np.array_equal(back.bin_index, block.bin_index)
    assert (back.n_bins, back.n_units, back.t0, back.dt) == (10, 5, 1.25, 1e-3)
    assert np.allclose(back.times(), [1.25, 1.25, 1.253, 1.259])


def test_reading_a_spike_message_imports_no_afferent_model():
    """The estimator node's first spike callback must not pay the afferent model's import.

    scipy and numba took 2-9 s on a busy machine inside that callback; a replay feeding
    the freshly started node lost the messages its reader history could not hold.
    """
    code = ("import sys\n"
            "from dexgrip_ros import estimator_node, msgconv\n"
            "from dexgrip_ros.core.sensing import SpikeBlock, UnitTable\n"
            "import numpy as np\n"
            "t = UnitTable(np.zeros(2, np.uint8), np.zeros(2), np.zeros(2))\n"
            "b = SpikeBlock(np.array([1]), np.array([0]), 1, 2, 0.0, 1e-3)\n"
            "msgconv.spikes_from_msg(msgconv.spikes_to_msg('thumb', t, b))\n"
            "heavy = sorted({'scipy', 'numba', 'torch', 'dexgrip_ros.afferents.model'}\n"
            "               & set(sys.modules))\n"
            "print(heavy)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, env=os.environ)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout


def test_bad_spikes_are_user_errors():
    block = SpikeBlock(np.array([1]), np.array([2]), 4, 5, 0.0, 1e-3)
    msg = mc.spikes_to_msg("finger", units(), block)
    msg.spike_unit = mc.to_field(np.array([5]), np.uint32)
    with pytest.raises(UserError, match="spike indices out of range"):
        mc.spikes_from_msg(msg)
    msg = mc.spikes_to_msg("finger", units(), block)
    msg.unit_x_m = msg.unit_x_m[:3]
    with pytest.raises(UserError, match="unit_x_m has 3 values, expected 5"):
        mc.spikes_from_msg(msg)
    with pytest.raises(UserError, match="block has 4 units, table 5"):
        mc.spikes_to_msg("finger", units(), SpikeBlock(np.array([1]), np.array([2]), 4, 4,
                                                         0.0, 1e-3))


def test_wrench_roundtrip_every_field():
    w = Wrench(np.array([0.1, -2.5, 3.0]), np.array([-0.01, 0.02, 0.03]))
    msg = mc.wrench_to_msg(w, 2.0005)
    assert isinstance(msg, WrenchStamped) and msg.header.frame_id == "world"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (2, 500_000)
    assert (msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z) == (0.1, -2.5, 3.0)
    assert (msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z) == (-0.01, 0.02, 0.03)
    back = mc.wrench_from_msg(msg)
    assert np.array_equal(back.force, w.force) and np.array_equal(back.torque, w.torque)
    msg.wrench.torque.y = float("nan")
    with pytest.raises(UserError, match="wrench: torque must be finite"):
        mc.wrench_from_msg(msg)


def test_pose_roundtrip_and_checks():
    q = np.array([0.1, -0.2, 0.3, 0.0])
    q[3] = math.sqrt(1 - q @ q)
    pose = Pose(np.array([0.01, -0.02, 0.04]), q)
    msg = mc.pose_to_msg(pose)
    assert (msg.position.x, msg.position.y, msg.position.z) == (0.01, -0.02, 0.04)
    assert (msg.orientation.x, msg.orientation.y, msg.orientation.z,
            msg.orientation.w) == tuple(q)
    stamped = PoseStamped(pose=msg)
    for m in (msg, stamped):
        back = mc.pose_from_msg(m)
        assert np.array_equal(back.position, pose.position)
        assert np.array_equal(back.orientation, q)
    msg.orientation.w = 0.5
    with pytest.raises(UserError, match="unit quaternion"):
        mc.pose_from_msg(msg)


def object_truth(**kw):
    f = dict(tick=9, stamp=0.09, pose=Pose(np.array([0.0, 0.001, 0.045]),
                                           np.array([0.0, 0.0, 0.0, 1.0])),
             table_contact=True, table_normal_n=1.23, mu_static={"thumb": 0.6, "finger": 0.4},
             mu_dynamic={"thumb": 0.5, "finger": 0.3}, mass_kg=0.2)
    f.update(kw)
    return ObjectTruth(**f)


def test_object_truth_roundtrip_every_field():
    truth = object_truth()
    msg = mc.object_truth_to_msg(truth)
    assert isinstance(msg, ObjectGroundTruth) and msg.header.frame_id == "world"
    assert (msg.tick, msg.table_contact, msg.table_normal_n, msg.mass_kg) == (9, True, 1.23, 0.2)
    assert (msg.mu_static_thumb, msg.mu_static_finger) == (0.6, 0.4)
    assert (msg.mu_dynamic_thumb, msg.mu_dynamic_finger) == (0.5, 0.3)
    assert msg.pose.position.z == 0.045
    back = mc.object_truth_from_msg(msg)
    assert (back.tick, back.table_contact, back.table_normal_n, back.mass_kg) == (9, True,
                                                                                  1.23, 0.2)
    assert abs(back.stamp - 0.09) < 1e-12
    assert back.mu_static == truth.mu_static and back.mu_dynamic == truth.mu_dynamic
    assert np.array_equal(back.pose.position, truth.pose.position)
    assert np.array_equal(back.pose.orientation, truth.pose.orientation)
    msg.mass_kg = 0.0
    with pytest.raises(UserError, match="mass_kg must be > 0"):
        mc.object_truth_from_msg(msg)
    with pytest.raises(UserError, match="mu_static needs one value per digit"):
        object_truth(mu_static={"thumb": 0.6})


def test_command_roundtrip_every_field():
    cmd = GripCommand(grip_force_n=3.5, load_force_thumb_n=-1.25, load_force_finger_n=2.0,
                      arm_velocity_mps=(0.01, -0.02, 0.1))
    msg = mc.command_to_msg(cmd, tick=42)
    assert (msg.tick, msg.grip_force_n, msg.load_force_thumb_n,
            msg.load_force_finger_n) == (42, 3.5, -1.25, 2.0)
    v = msg.arm_velocity_mps
    assert (v.x, v.y, v.z) == (0.01, -0.02, 0.1)
    assert mc.command_from_msg(msg) == cmd


@pytest.mark.parametrize("field, value, match", [
    ("grip_force_n", float("nan"), "grip_force_n must be finite"),
    ("grip_force_n", -1.0, "grip_force_n must be >= 0"),
    ("load_force_finger_n", 80.0, "load_force_finger_n=80 N exceeds"),
])
def test_bad_commands_are_user_errors(field, value, match):
    msg = GripCommandMsg(tick=0)
    setattr(msg, field, value)
    with pytest.raises(UserError, match=match):
        mc.command_from_msg(msg)
    with pytest.raises(UserError, match=match):
        mc.command_to_msg(GripCommand(**{field: value}), tick=0)


def test_spec_roundtrip_every_field():
    materials = load_materials()
    wood = materials["wood"]
    spec = ObjectSpec.from_dict({"material": "wood", "mass_kg": 0.25, "size_m": (0.05, 0.04,
                                                                                   0.07),
                                 "surface_angle_deg": 5.0, "com_offset_m": (0.001, 0.0, -0.01),
                                 "visual_id": "pine"}, materials)
    msg = mc.spec_to_msg(spec, materials)
    assert (msg.material, msg.visual_id, msg.mass_kg, msg.mu_override) == ("wood", "pine",
                                                                           0.25, 0.0)
    assert (msg.size_m.x, msg.size_m.y, msg.size_m.z) == (0.05, 0.04, 0.07)
    assert math.isclose(msg.surface_angle_rad, math.radians(5.0))
    assert (msg.com_offset_m.x, msg.com_offset_m.y, msg.com_offset_m.z) == (0.001, 0.0, -0.01)
    back = mc.spec_from_msg(msg, materials)
    assert back.material == wood and back.material_finger is None
    assert (back.mass, back.size_m, back.com_offset_m, back.visual_id) == (
        0.25, (0.05, 0.04, 0.07), (0.001, 0.0, -0.01), "pine")
    assert math.isclose(back.surface_angle_deg, 5.0)
    # a look-alike with other friction travels as mu_override; density-based mass as 0
    slick = Material("wood", 0.3, 0.3 * wood.mu_dynamic / wood.mu_static, wood.density_kg_m3,
                     "test")
    spec2 = ObjectSpec(material=slick, mass_kg=None).validate()
    msg2 = mc.spec_to_msg(spec2, materials)
    assert (msg2.mu_override, msg2.mass_kg) == (0.3, 0.0)
    back2 = mc.spec_from_msg(msg2, materials)
    assert back2.material.mu_static == 0.3
    assert math.isclose(back2.material.mu_dynamic, slick.mu_dynamic)
    assert math.isclose(back2.mass, spec2.mass)


def test_bad_specs_are_user_errors():
    materials = load_materials()
    spec = ObjectSpec.from_dict({"material": "wood"}, materials)
    msg = mc.spec_to_msg(spec, materials)
    msg.material = "unobtainium"
    with pytest.raises(UserError, match="unknown material 'unobtainium' \\(known: "):
        mc.spec_from_msg(msg, materials)
    msg = mc.spec_to_msg(spec, materials)
    msg.mu_override = 5.0
    with pytest.raises(UserError, match="mu_override must be in \\(0, 3\\]"):
        mc.spec_from_msg(msg, materials)
    msg = mc.spec_to_msg(spec, materials)
    msg.mass_kg = -1.0
    with pytest.raises(UserError, match="mass_kg must be in"):
        mc.spec_from_msg(msg, materials)
    msg = mc.spec_to_msg(spec, materials)
    msg.mu_override_finger = -0.5
    with pytest.raises(UserError, match="mu_override_finger must be in"):
        mc.spec_from_msg(msg, materials)
    msg = mc.spec_to_msg(spec, materials)
    msg.material_finger = "unobtainium"
    with pytest.raises(UserError, match="unknown material 'unobtainium'"):
        mc.spec_from_msg(msg, materials)


def test_spec_with_two_face_materials_roundtrips():
    materials = load_materials()
    two = ObjectSpec.from_dict({"material": "wood", "material_finger": "suede"}, materials)
    msg = mc.spec_to_msg(two, materials)
    assert (msg.material, msg.material_finger, msg.mu_override, msg.mu_override_finger) == (
        "wood", "suede", 0.0, 0.0)
    back = mc.spec_from_msg(msg, materials)
    assert back.face_materials == {"thumb": materials["wood"], "finger": materials["suede"]}
    # the same material on both faces, the finger's friction overridden
    wood = materials["wood"]
    slick = Material("wood", 0.3, 0.3 * wood.mu_dynamic / wood.mu_static, wood.density_kg_m3,
                     "test")
    odd = ObjectSpec(material=wood, material_finger=slick).validate()
    msg = mc.spec_to_msg(odd, materials)
    assert (msg.material_finger, msg.mu_override_finger) == ("", 0.3)
    back = mc.spec_from_msg(msg, materials)
    assert back.face_materials["thumb"] == wood
    assert back.face_materials["finger"].mu_static == 0.3
    # overridden thumb, catalogue finger
    odd2 = ObjectSpec(material=slick, material_finger=wood).validate()
    back2 = mc.spec_from_msg(mc.spec_to_msg(odd2, materials), materials)
    assert back2.face_materials["thumb"].mu_static == 0.3
    assert back2.face_materials["finger"].mu_static == wood.mu_static


def test_percept_roundtrip_every_field():
    p = ObjectPercept(visual_id="box", material="unknown", size_m=(0.05, 0.041, 0.08),
                      surface_angle_rad=0.1, position_m=(0.0, 0.002, 0.04))
    msg = mc.percept_to_msg(p, 0.5)
    assert isinstance(msg, ObjectPerceptMsg) and msg.header.frame_id == "world"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 500_000_000)
    assert (msg.visual_id, msg.material, msg.surface_angle_rad) == ("box", "unknown", 0.1)
    assert (msg.size_m.x, msg.size_m.y, msg.size_m.z) == (0.05, 0.041, 0.08)
    assert (msg.position_m.x, msg.position_m.y, msg.position_m.z) == (0.0, 0.002, 0.04)
    assert mc.percept_from_msg(msg) == p
    msg.size_m.y = 0.0
    with pytest.raises(UserError, match="size_m must be 3 positive numbers"):
        mc.percept_from_msg(msg)


def test_memory_records_roundtrip_every_field():
    rec = MaterialRecord("suede", 350.0, 1.25, 0.8, 3, 1700000000.5)
    msg = mc.record_to_msg(rec)
    assert (msg.material, msg.density_kg_m3, msg.force_ratio, msg.friction,
            msg.lift_count) == ("suede", 350.0, 1.25, 0.8, 3)
    assert msg.last_update == Time(sec=1700000000, nanosec=500_000_000)
    assert mc.record_from_msg(msg) == rec
    obj = LastObject("box", "wood", 1.5, 1.6, 1.96, 1700000001.25)
    msg = mc.last_object_to_msg(obj)
    assert (msg.visual_id, msg.material, msg.force_ratio_thumb, msg.force_ratio_finger,
            msg.weight_n) == ("box", "wood", 1.5, 1.6, 1.96)
    assert msg.stamp == Time(sec=1700000001, nanosec=250_000_000)
    assert mc.last_object_from_msg(msg) == obj



def test_slip_estimate_roundtrip_every_field():
    from dexgrip_ros.core.estimates import SlipEstimate

    est = SlipEstimate("finger", 41, 0.5, 0.375, 88, True)
    msg = mc.slip_to_msg(est)
    assert (msg.tick, msg.digit, msg.slip_share, msg.contact_taxels, msg.onset) == \
        (41, "finger", 0.375, 88, True)
    assert msg.header.frame_id == "finger_pad" and mc.seconds(msg.header.stamp) == 0.5
    assert mc.slip_from_msg(msg) == est
    msg.slip_share = 1.5
    with pytest.raises(UserError, match="share"):
        mc.slip_from_msg(msg)
    msg.slip_share, msg.digit = 0.2, "toe"
    with pytest.raises(UserError, match="digit"):
        mc.slip_from_msg(msg)


def test_friction_estimate_roundtrip_every_field():
    from dexgrip_ros.core.estimates import FrictionEstimate

    est = FrictionEstimate("thumb", 23, 0.25, 0.8)
    msg = mc.friction_to_msg(est)
    assert (msg.tick, msg.digit, msg.mu, msg.force_ratio, msg.mu_fused) == \
        (23, "thumb", 0.8, 1.25, 0.8)
    assert math.isnan(msg.mu_memory) and mc.seconds(msg.header.stamp) == 0.25
    assert mc.friction_from_msg(msg) == est
    fused = mc.friction_to_msg(est, mu_memory=0.6, mu_fused=0.7)
    assert (fused.mu_memory, fused.mu_fused) == (0.6, 0.7)
    msg.mu = float("inf")
    with pytest.raises(UserError, match="mu"):
        mc.friction_from_msg(msg)


def test_a_rejected_spec_echoes_no_oversized_string():
    """A 10^6-character material or visual id is named in a line, not copied into it:
    sim_node logs every rejection (its /rosout history keeps 1000 lines) and returns it
    in the response, so a whole echo grew its RSS with every hostile reset (issue 12)."""
    materials = load_materials()
    spec = ObjectSpec.from_dict({"material": "wood"}, materials)
    for field, value in (("material", "w" * 10**6), ("visual_id", "\x01" + "v" * 10**6)):
        msg = mc.spec_to_msg(spec, materials)
        setattr(msg, field, value)
        with pytest.raises(UserError) as err:
            mc.spec_from_msg(msg, materials)
        assert len(str(err.value)) < 400
        assert "1000001 characters" in str(err.value) or "1000000 characters" in str(err.value)


# -- estimates, grasp state, the Lift action -------------------------------------------
def test_grasp_state_roundtrip_every_field():
    from dexgrip_ros.core.state import GraspState

    st = GraspState(tick=5, stamp=0.0625, phase="load", grip_force_n=3.5, load_force_n=(1.0, 1.25),
                    force_ratio=(3.5, 2.8), estimated_weight_n=1.96,
                    events=("contact", "slip_thumb"))
    msg = mc.grasp_state_to_msg(st)
    assert (msg.tick, msg.phase, msg.grip_force_n, msg.load_force_thumb_n,
            msg.load_force_finger_n, msg.force_ratio_thumb, msg.force_ratio_finger,
            msg.estimated_weight_n, list(msg.events)) == (
        5, "load", 3.5, 1.0, 1.25, 3.5, 2.8, 1.96, ["contact", "slip_thumb"])
    assert mc.grasp_state_from_msg(msg) == st
    msg.grip_force_n = math.nan
    with pytest.raises(UserError, match="grip_force_n"):
        mc.grasp_state_from_msg(msg)


def test_lift_goal_roundtrip_every_field():
    from dexgrip_ros.control.api import LiftGoal

    goal = LiftGoal(target_height_m=0.03, hold_duration_s=1.5, destination_m=(0.02, -0.01))
    p = ObjectPercept(visual_id="box", material="unknown", size_m=(0.05, 0.04, 0.08),
                      surface_angle_rad=0.1, position_m=(0.0, 0.0, 0.04))
    msg = mc.lift_goal_to_msg(goal, p, 1.0)
    assert (msg.target_height_m, msg.hold_duration_s, msg.destination_m.x, msg.destination_m.y,
            msg.destination_m.z) == (0.03, 1.5, 0.02, -0.01, 0.0)
    assert mc.lift_goal_from_msg(msg) == (goal, p)
    assert mc.lift_goal_from_msg(mc.lift_goal_to_msg(goal)) == (goal, None)
    for field, value, match in (("target_height_m", math.nan, "target_height_m"),
                                ("target_height_m", -0.01, "target_height_m"),
                                ("hold_duration_s", math.inf, "hold_duration_s")):
        bad = mc.lift_goal_to_msg(goal)
        setattr(bad, field, value)
        with pytest.raises(UserError, match=match):
            mc.lift_goal_from_msg(bad)
    bad = mc.lift_goal_to_msg(goal)
    bad.destination_m.x = 0.5
    with pytest.raises(UserError, match="out of reach"):
        mc.lift_goal_from_msg(bad)
    bad.destination_m.x, bad.destination_m.z = 0.0, 0.1
    with pytest.raises(UserError, match="z must be 0"):
        mc.lift_goal_from_msg(bad)


def test_lift_result_roundtrip_every_field():
    from dexgrip_ros.control.api import LiftReport

    rep = LiftReport(outcome="dropped", reason="contact lost", lifted=True, released=False,
                     duration_s=1.2, time_to_liftoff_s=0.4, peak_grip_force_n=6.5,
                     max_slip_share=0.9, slip_events=3, estimated_weight_n=2.0,
                     friction=(0.5, 0.7), phases=["preload", "load", "done"],
                     metrics={"a": 1.5, "b": [1, 2]})
    res = mc.lift_result_to_msg(rep)
    assert (res.success, res.outcome, res.reason, res.lifted, res.dropped, res.released,
            res.duration_s, res.time_to_liftoff_s, res.peak_grip_force_n, res.max_slip_share,
            res.slip_events, res.estimated_weight_n, res.friction_thumb, res.friction_finger,
            list(res.phases)) == (False, "dropped", "contact lost", True, True, False, 1.2, 0.4,
                                  6.5, 0.9, 3, 2.0, 0.5, 0.7, ["preload", "load", "done"])
    assert mc.lift_result_from_msg(res) == rep
    ok = mc.lift_result_to_msg(LiftReport(outcome="released", released=True, lifted=True))
    assert ok.success and not ok.dropped and ok.metrics_json == "{}"
    res.metrics_json = "[1]"
    with pytest.raises(UserError, match="JSON object"):
        mc.lift_result_from_msg(res)


def test_lift_feedback_roundtrip_every_field():
    msg = mc.lift_feedback_to_msg("static", 4.0, 2.0, 0.1)
    assert mc.lift_feedback_from_msg(msg) == {"phase": "static", "grip_force_n": 4.0,
                                              "load_force_n": 2.0, "slip_share": 0.1}


# -- a publisher's message refilled every tick (MessageCache) -------------------------
def _refills():
    """(conversion, value A, value B) per stream: B differs from A in every field."""
    from dexgrip_ros.core.estimates import SlipEstimate
    from dexgrip_ros.core.state import GraspState

    def block(n, digit, tick, stamp, pitch, period):
        f = {k: RNG.normal(0, 1, (n, R + n % 2, C)).astype(np.float32)
             for k in ("normal_n", "shear_x_n", "shear_y_n")}
        return TaxelBlock(digit, tick, stamp, pitch, period, **f)

    def truth(n, digit, tick, stamp, period):
        shape = (n, R, C + n % 2)
        return TaxelTruth(digit, tick, stamp, period, RNG.random(shape) > 0.3,
                          RNG.random(shape) > 0.6, RNG.random(n), RNG.random(n),
                          RNG.random((n, 2)))

    def spikes(n_units, t0, dt, n_bins, k):
        table = UnitTable(RNG.integers(0, 4, n_units).astype(np.uint8),
                          RNG.random(n_units).astype(np.float32),
                          RNG.random(n_units).astype(np.float32))
        return table, SpikeBlock(RNG.integers(0, n_units, k), RNG.integers(0, n_bins, k),
                                 n_bins, n_units, t0, dt)

    q = np.array([0.1, -0.2, 0.3, 0.0])
    q[3] = math.sqrt(1 - q @ q)
    ta, tb = spikes(5, 1.25, 1e-3, 10, 4), spikes(7, 2.5, 5e-4, 3, 9)
    return [
        (mc.taxels_to_msg, (block(4, "finger", 17, 12.3, 1.25e-3, 5e-4),),
         (block(3, "thumb", 18, 0.5, 1e-3, 1e-3),)),
        (mc.taxel_truth_to_msg, (truth(4, "thumb", 3, 0.031, 1e-3),),
         (truth(5, "finger", 4, 7.25, 5e-4),)),
        (mc.spikes_to_msg, ("thumb", *ta), ("finger", *tb)),
        (mc.wrench_to_msg, (Wrench(np.array([0.1, -2.5, 3.0]), np.array([-0.01, 0.02, 0.03])),
                            2.0005), (Wrench(np.array([1.0, 2.0, -3.0]), np.array([0.3, 0.2, 0.1])),
                                      4.5, "finger_pad")),
        (mc.object_truth_to_msg, (object_truth(),),
         (object_truth(tick=10, stamp=1.5, pose=Pose(np.array([0.1, 0.2, 0.3]), q),
                       table_contact=False, table_normal_n=0.5, mu_static={"thumb": 0.9,
                       "finger": 0.8}, mu_dynamic={"thumb": 0.7, "finger": 0.6}, mass_kg=0.3),)),
        (mc.command_to_msg, (GripCommand(3.5, -1.25, 2.0, (0.01, -0.02, 0.1)), 42),
         (GripCommand(1.0, 2.0, -3.0, (0.3, 0.2, -0.1)), 43)),
        (mc.slip_to_msg, (SlipEstimate("finger", 41, 0.5, 0.375, 88, True),),
         (SlipEstimate("thumb", 42, 0.75, 0.125, 3, False),)),
        (mc.grasp_state_to_msg,
         (GraspState(tick=5, stamp=0.0625, phase="load", grip_force_n=3.5,
                     load_force_n=(1.0, 1.25), force_ratio=(3.5, 2.8), estimated_weight_n=1.96,
                     events=("contact", "slip_thumb")),),
         (GraspState(tick=6, stamp=0.5, phase="static", grip_force_n=4.5,
                     load_force_n=(2.0, 2.25), force_ratio=(1.5, 1.8), estimated_weight_n=2.5,
                     events=()),)),
    ]


@pytest.mark.parametrize("to_msg, a, b", _refills(),
                         ids=lambda v: getattr(v, "__name__", "") or None)
def test_a_refilled_message_serialises_as_a_new_one(to_msg, a, b):
    """A publisher's message filled again (MessageCache) is field for field a fresh one,
    as sent (serialised and read back; the raw bytes differ in CDR's padding only)."""
    from rclpy.serialization import deserialize_message, serialize_message

    def sent(m):
        return deserialize_message(serialize_message(m), type(m))

    fresh_a, fresh_b = to_msg(*a), to_msg(*b)
    assert fresh_a != fresh_b
    msg = to_msg(*a)
    assert to_msg(*b, msg=msg) is msg
    assert msg == fresh_b and sent(msg) == sent(fresh_b)
    assert to_msg(*a, msg=msg) == fresh_a and sent(msg) == sent(fresh_a)


def test_message_cache_keeps_one_message_per_key():
    cache = mc.MessageCache()
    m = cache.get(("taxels", "thumb"), TaxelArray)
    assert cache.get(("taxels", "thumb"), TaxelArray) is m
    assert cache.get(("taxels", "finger"), TaxelArray) is not m


def test_a_refused_command_leaves_the_refilled_message_alone():
    msg = mc.command_to_msg(GripCommand(3.5), 4)
    with pytest.raises(UserError, match="grip_force_n must be finite"):
        mc.command_to_msg(GripCommand(float("nan")), 5, msg=msg)
    assert msg == mc.command_to_msg(GripCommand(3.5), 4)


# -- a TaxelArray read in place from its CDR bytes (raw subscriptions) ------------------
def _decoded_alike(decode, typed, got):
    """(decode(typed), decode(got)); or None once both raised the same UserError."""
    try:
        want = decode(typed)
    except UserError as exc:
        with pytest.raises(UserError) as err:
            decode(got)
        assert str(err.value) == str(exc)
        return None
    return want, decode(got)


def _taxel_fields(m):
    return (m.header.stamp.sec, m.header.stamp.nanosec, m.tick, m.digit, m.rows, m.cols,
            m.pitch_m, m.sample_period_s, m.num_samples,
            *(np.asarray(mc.from_field(getattr(m, k), np.float32)).tobytes()
              for k in ("normal_n", "shear_x_n", "shear_y_n")))


@pytest.mark.parametrize("digit, frame, shape", [
    ("finger", "finger_pad", (S, R, C)), ("thumb", "", (1, 1, 1)), ("thumb", "é" * 3, (2, 1, 3)),
    ("toe", "x" * 7, (S, R, C)), ("", "world", (1, 2, 2)), ("ñ", "a", (1, 1, 2)),
    ("thumb", "a", (0, 0, 0)),
])
def test_taxel_bytes_read_as_rclpy_reads_them(digit, frame, shape):
    """taxel_array_from_cdr(serialised message) has the message's every field, and
    taxels_from_msg gives the same block (or the same UserError) for both."""
    from rclpy.serialization import deserialize_message, serialize_message

    msg = TaxelArray(digit=digit, tick=2**40 + 3, rows=shape[1], cols=shape[2],
                     pitch_m=1.25e-3, sample_period_s=5e-4, num_samples=shape[0])
    msg.header.stamp, msg.header.frame_id = mc.to_time(1797169337.038806728), frame
    for k in ("normal_n", "shear_x_n", "shear_y_n"):
        setattr(msg, k, mc.to_field(RNG.normal(0, 1, shape), np.float32))
    raw = serialize_message(msg)
    got, typed = mc.taxel_array_from_cdr(raw), deserialize_message(raw, TaxelArray)
    plain = digit.isascii()     # an empty string is its NUL: read in place too
    assert isinstance(got, mc.TaxelArrayView if plain else TaxelArray)
    assert _taxel_fields(got) == _taxel_fields(typed) == _taxel_fields(msg)
    pair = _decoded_alike(mc.taxels_from_msg, typed, got)
    if pair is None:
        return
    want, block = pair
    for k in ("digit", "tick", "stamp", "pitch_m", "sample_period_s"):
        assert getattr(block, k) == getattr(want, k), k
    for k in ("normal_n", "shear_x_n", "shear_y_n"):
        a, b = getattr(block, k), getattr(want, k)
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), k
        assert a.flags.writeable and a.flags.aligned   # as the afferent kernel's fast path needs


@pytest.mark.parametrize("change, match", [
    (lambda m: setattr(m, "rows", 0), "samples x rows x cols"),
    (lambda m: setattr(m, "shear_x_n", m.shear_x_n[:-1]), "shear_x_n has 59 values, expected 60"),
    (lambda m: m.normal_n.__setitem__(7, float("nan")), "normal_n must be finite"),
    (lambda m: m.shear_y_n.__setitem__(0, float("-inf")), "shear_y_n must be finite"),
    (lambda m: setattr(m, "digit", "toe"), "digit must be one of thumb, finger"),
    (lambda m: setattr(m, "pitch_m", -1.0), "pitch_m must be > 0"),
])
def test_bad_taxel_bytes_are_the_same_user_errors(change, match):
    from rclpy.serialization import serialize_message

    msg = mc.taxels_to_msg(taxel_block())
    change(msg)
    with pytest.raises(UserError, match=match):
        mc.taxels_from_msg(mc.taxel_array_from_cdr(serialize_message(msg)))


def test_taxel_bytes_that_are_no_message_are_a_user_error():
    from rclpy.serialization import serialize_message

    raw = serialize_message(mc.taxels_to_msg(taxel_block()))
    for bad in (raw[:-1], raw[:40], raw + b"\x00" * 3, b"", b"\x00\x01\x00\x00" + b"\xff" * 40):
        try:
            got = mc.taxel_array_from_cdr(bad)
        except UserError as exc:
            assert "not a serialised TaxelArray" in str(exc)
            continue
        # rclpy reads some (trailing padding): then it is the typed message, as before
        assert isinstance(got, TaxelArray)


@pytest.mark.parametrize("digit, n_units, n_spikes", [
    ("thumb", 5, 4), ("finger", 772, 60), ("toe", 3, 0), ("", 1, 1), ("ü", 2, 1),
])
def test_spike_bytes_read_as_rclpy_reads_them(digit, n_units, n_spikes):
    from dexgrip_interfaces.msg import AfferentSpikes
    from rclpy.serialization import deserialize_message, serialize_message

    msg = AfferentSpikes(digit=digit, bin_width_s=1e-3, num_bins=10)
    msg.header.stamp, msg.header.frame_id = mc.to_time(12.5), "x_pad"
    msg.unit_class = mc.to_field(RNG.integers(0, 4, n_units), np.uint8)
    msg.unit_x_m = mc.to_field(RNG.random(n_units), np.float32)
    msg.unit_y_m = mc.to_field(RNG.random(n_units), np.float32)
    msg.spike_unit = mc.to_field(RNG.integers(0, n_units, n_spikes), np.uint32)
    msg.spike_bin = mc.to_field(RNG.integers(0, 10, n_spikes), np.uint32)
    raw = serialize_message(msg)
    got, typed = mc.spikes_msg_from_cdr(raw), deserialize_message(raw, AfferentSpikes)
    assert isinstance(got, mc.AfferentSpikesView if digit.isascii() else AfferentSpikes)
    for name in AfferentSpikes.get_fields_and_field_types():
        if name != "header":
            a, b = getattr(got, name), getattr(typed, name)
            assert type(a) is type(b) and a == b, name
    assert (got.header.stamp.sec, got.header.stamp.nanosec) == (12, 500_000_000)
    pair = _decoded_alike(mc.spikes_from_msg, typed, got)
    if pair is None:
        return
    want, (d, units, block) = pair
    assert d == want[0] and units is want[1]          # the digit's one decoded table
    for k in ("unit_index", "bin_index"):
        assert np.array_equal(getattr(block, k), getattr(want[2], k)), k
    assert (block.n_bins, block.n_units, block.t0, block.dt) == (
        want[2].n_bins, want[2].n_units, want[2].t0, want[2].dt)


def test_spike_bytes_that_are_no_message_are_a_user_error():
    from rclpy.serialization import serialize_message

    block = SpikeBlock(np.array([1]), np.array([2]), 4, 5, 0.0, 1e-3)
    raw = serialize_message(mc.spikes_to_msg("finger", units(), block))
    assert isinstance(mc.spikes_msg_from_cdr(raw), mc.AfferentSpikesView)
    for bad in (raw[:-4], raw[:30], b"\x00\x01\x00\x00" + b"\xff" * 40):
        with pytest.raises(UserError, match="not a serialised AfferentSpikes"):
            mc.spikes_msg_from_cdr(bad)


def _wrench_msg():
    return mc.wrench_to_msg(Wrench(np.array([0.1, -2.5, 3.0]), np.array([-0.01, 0.02, 0.03])),
                            2.0005, "finger_pad")


def _slip_msg(digit="finger"):
    from dexgrip_ros.core.estimates import SlipEstimate

    msg = mc.slip_to_msg(SlipEstimate("finger", 41, 0.5, 0.375, 88, True))
    msg.digit = digit
    return msg


@pytest.mark.parametrize("make, read, decode, view", [
    (_wrench_msg, mc.wrench_msg_from_cdr, mc.wrench_from_msg, mc.WrenchStampedView),
    (_slip_msg, mc.slip_msg_from_cdr, mc.slip_from_msg, mc.SlipEstimateView),
    (lambda: _slip_msg("toe"), mc.slip_msg_from_cdr, mc.slip_from_msg, mc.SlipEstimateView),
    (lambda: _slip_msg("ü"), mc.slip_msg_from_cdr, mc.slip_from_msg, type(_slip_msg())),
])
def test_small_stream_bytes_read_as_rclpy_reads_them(make, read, decode, view):
    from rclpy.serialization import deserialize_message, serialize_message

    msg = make()
    raw = serialize_message(msg)
    got, typed = read(raw), deserialize_message(raw, type(msg))
    assert isinstance(got, view)
    pair = _decoded_alike(decode, typed, got)
    if pair is None:
        return
    want, back = pair
    if isinstance(want, Wrench):
        assert np.array_equal(back.force, want.force) and np.array_equal(back.torque,
                                                                         want.torque)
    else:
        assert back == want
    for bad in (raw[:-1], raw[:20]):
        with pytest.raises(UserError, match="not a serialised"):
            read(bad)
    longer = read(raw + b"\x00")        # rclpy ignores trailing bytes: its message, then
    assert isinstance(longer, type(msg)) and longer == typed


def test_a_slip_onset_byte_other_than_0_or_1_reads_as_rclpy_reads_it():
    from rclpy.serialization import deserialize_message, serialize_message

    raw = bytearray(serialize_message(_slip_msg()))
    assert raw[-1] == 1                         # onset: the last byte
    raw[-1] = 2
    got = mc.slip_msg_from_cdr(bytes(raw))      # not read in place: rclpy's reading
    assert got == deserialize_message(bytes(raw), type(_slip_msg()))
