"""Properties of the message decoders under any input (hypothesis), issue 12's fuzz item.

Every decoder either returns a value its consumers can trust (finite, in range,
the declared shape) or raises UserError: never another exception.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from dexgrip_interfaces.msg import AfferentSpikes, GripCommand, ObjectSpec, TaxelArray
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dexgrip_ros import msgconv
from dexgrip_ros.core.command import MAX_FORCE_N, MAX_SPEED_MPS
from dexgrip_ros.core.materials import load_materials
from dexgrip_ros.core.objects import MAX_MASS_KG, MIN_MASS_KG
from dexgrip_ros.core.sensing import MAX_GRID
from dexgrip_ros.errors import UserError

SETTINGS = settings(max_examples=250, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])
F32 = st.floats(width=32, allow_nan=True, allow_infinity=True)
F64 = st.floats(allow_nan=True, allow_infinity=True)
SMALL = st.one_of(st.integers(0, 4), st.sampled_from([MAX_GRID, MAX_GRID + 1, 2**32 - 1]))
TEXT = st.one_of(st.sampled_from(["thumb", "finger", "", "Thumb", "thumb\x00", "wood",
                                  "plastic", "\x1b[31mred", "a\nb"]), st.text(max_size=20))


@st.composite
def taxel_arrays(draw):
    rows, cols, n = draw(SMALL), draw(SMALL), draw(SMALL)
    size = rows * cols * n if rows * cols * n <= 4096 else draw(st.integers(0, 64))
    msg = TaxelArray(digit=draw(TEXT), tick=draw(st.integers(0, 2**64 - 1)), rows=rows,
                     cols=cols, num_samples=n, pitch_m=draw(F64), sample_period_s=draw(F64))
    for name in ("normal_n", "shear_x_n", "shear_y_n"):
        length = draw(st.sampled_from([size, size, size, max(size - 1, 0), size + 1]))
        values = draw(st.lists(F32, min_size=min(length, 3), max_size=min(length, 3)))
        arr = np.zeros(length, np.float32)
        arr[:len(values)] = values
        setattr(msg, name, msgconv.to_field(arr, np.float32))
    msg.header.stamp.sec = draw(st.integers(-2**31, 2**31 - 1))
    msg.header.stamp.nanosec = draw(st.integers(0, 2**32 - 1))
    return msg


@SETTINGS
@given(taxel_arrays())
def test_taxel_decoding_gives_a_trustworthy_block_or_a_user_error(msg):
    try:
        block = msgconv.taxels_from_msg(msg)
    except UserError:
        return
    shape = (msg.num_samples, msg.rows, msg.cols)
    assert block.digit in ("thumb", "finger")
    assert 1 <= msg.rows <= MAX_GRID and 1 <= msg.cols <= MAX_GRID
    for arr in (block.normal_n, block.shear_x_n, block.shear_y_n):
        assert arr.shape == shape and np.isfinite(arr).all()
    assert block.pitch_m > 0 and block.sample_period_s > 0 and math.isfinite(block.stamp)
    again = msgconv.taxels_from_msg(msgconv.taxels_to_msg(block))   # and it round-trips
    np.testing.assert_array_equal(again.normal_n, block.normal_n)
    assert (again.digit, again.tick, again.rows, again.cols) == (block.digit, block.tick,
                                                                 block.rows, block.cols)


@SETTINGS
@given(st.tuples(F64, F64, F64, F64, F64, F64), st.integers(0, 2**64 - 1))
def test_command_decoding_is_within_the_hands_limits_or_a_user_error(values, tick):
    msg = GripCommand(tick=tick, grip_force_n=values[0], load_force_thumb_n=values[1],
                      load_force_finger_n=values[2])
    msg.arm_velocity_mps.x, msg.arm_velocity_mps.y, msg.arm_velocity_mps.z = values[3:]
    try:
        cmd = msgconv.command_from_msg(msg)
    except UserError:
        return
    assert 0.0 <= cmd.grip_force_n <= MAX_FORCE_N
    assert abs(cmd.load_force_thumb_n) <= MAX_FORCE_N >= abs(cmd.load_force_finger_n)
    assert all(abs(v) <= MAX_SPEED_MPS for v in cmd.arm_velocity_mps)


MATERIALS = load_materials()


def mostly(lo: float, hi: float):
    """Floats mostly in a plausible range (so later checks are reached), else anything."""
    return st.one_of(st.floats(lo, hi), st.floats(lo, hi), st.floats(lo, hi), F64)


@SETTINGS
@given(st.one_of(st.sampled_from(sorted(MATERIALS)), st.sampled_from(sorted(MATERIALS)), TEXT),
       st.tuples(mostly(0.02, 0.1), mostly(0.02, 0.06), mostly(0.02, 0.1)),
       st.one_of(mostly(0.05, 1.0), st.just(0.0)), mostly(-0.3, 0.3),
       st.one_of(st.just(0.0), mostly(0.1, 1.5)), TEXT)
def test_spec_decoding_gives_a_simulable_object_or_a_user_error(material, size, mass, angle,
                                                                mu, visual_id):
    msg = ObjectSpec(material=material if material else "wood", mass_kg=mass,
                     surface_angle_rad=angle, mu_override=mu, visual_id=visual_id)
    msg.size_m.x, msg.size_m.y, msg.size_m.z = size
    try:
        spec = msgconv.spec_from_msg(msg, MATERIALS)
    except UserError:
        return
    assert MIN_MASS_KG <= spec.mass <= MAX_MASS_KG
    assert all(0 < s < 1 for s in spec.size_m)
    assert all(0 < m.mu_static <= 3 for m in spec.face_materials.values())
    assert spec.visual_id and spec.visual_id.isprintable() and spec.visual_id.strip() == \
        spec.visual_id                       # vision's label: no control characters


@st.composite
def spike_messages(draw):
    n = draw(st.integers(0, 6))
    msg = AfferentSpikes(digit=draw(TEXT), bin_width_s=draw(F64),
                         num_bins=draw(st.integers(0, 2**32 - 1)))
    msg.unit_class = msgconv.to_field(np.array(draw(st.lists(st.integers(0, 255), min_size=n,
                                                             max_size=n)), np.uint8), np.uint8)
    k = draw(st.sampled_from([n, n, max(n - 1, 0), n + 1]))
    msg.unit_x_m = msgconv.to_field(np.array(draw(st.lists(F32, min_size=k, max_size=k)),
                                             np.float32), np.float32)
    msg.unit_y_m = msgconv.to_field(np.zeros(n, np.float32), np.float32)
    events = draw(st.integers(0, 5))
    msg.spike_unit = msgconv.to_field(np.array(draw(st.lists(
        st.integers(0, 2**32 - 1), min_size=events, max_size=events)), np.uint32), np.uint32)
    msg.spike_bin = msgconv.to_field(np.array(draw(st.lists(
        st.integers(0, 2**32 - 1), min_size=events, max_size=events)), np.uint32), np.uint32)
    return msg


@SETTINGS
@given(spike_messages())
def test_spike_decoding_gives_events_inside_the_table_or_a_user_error(msg):
    try:
        digit, units, block = msgconv.spikes_from_msg(msg)
    except UserError:
        return
    assert digit in ("thumb", "finger")
    assert block.n_units == len(msg.unit_class) and 1 <= block.n_bins
    assert (block.unit_index < block.n_units).all() and (block.bin_index < block.n_bins).all()
    assert np.isfinite(units.x_m).all() and np.isfinite(units.y_m).all()
    assert set(np.unique(units.unit_class)) <= {0, 1, 2, 3}


def _bytes_decode_as_rclpy(msg, read_raw, decode, at: int, byte: int) -> None:
    """``msg``'s bytes read in place (``read_raw``) decode as rclpy's message does; so do
    its bytes with the byte at ``at`` set to ``byte``, and cut at ``at``, unless the reader
    refuses them with a UserError (bytes it reads that rclpy cannot deserialise: a bug)."""
    from rclpy.serialization import deserialize_message, serialize_message

    raw = serialize_message(msg)
    _same_outcome(decode, deserialize_message(raw, type(msg)), read_raw(raw))
    bad = bytearray(raw)
    bad[at % len(bad)] = byte
    for corrupt in (bytes(bad), raw[:at % len(raw)]):
        try:
            read = read_raw(corrupt)
        except UserError:
            continue
        try:
            typed = deserialize_message(corrupt, type(msg))
        except Exception:  # noqa: BLE001 - rclpy refuses what the reader read: a bug
            pytest.fail("read bytes rclpy cannot deserialise")
        _same_outcome(decode, typed, read)


def _same_outcome(decode, typed, view):
    """decode(typed) and decode(view) give equal results, or the same UserError."""
    try:
        want = decode(typed)
    except UserError as exc:
        with pytest.raises(UserError) as err:
            decode(view)
        assert str(err.value) == str(exc)
        return
    got = decode(view)
    if isinstance(want, tuple):                     # spikes: (digit, table, block)
        assert got[0] == want[0] and got[1] is want[1]
        want, got = want[2], got[2]
    for name, a in vars(want).items() if hasattr(want, "__dict__") else ():
        b = getattr(got, name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), name
        else:
            assert a == b or (a != a and b != b), name


@st.composite
def plausible_taxel_arrays(draw):
    """Mostly valid TaxelArrays (the decoders' success path), some values bad."""
    n, rows, cols = (draw(st.integers(1, 4)) for _ in range(3))
    msg = TaxelArray(digit=draw(st.sampled_from(["thumb", "finger"])),
                     tick=draw(st.integers(0, 2**64 - 1)), rows=rows, cols=cols,
                     num_samples=n, pitch_m=draw(st.floats(1e-4, 1e-2)),
                     sample_period_s=draw(st.floats(1e-4, 1e-2)))
    for name in ("normal_n", "shear_x_n", "shear_y_n"):
        values = draw(st.lists(st.floats(width=32, allow_nan=draw(st.booleans())),
                               min_size=n * rows * cols, max_size=n * rows * cols))
        setattr(msg, name, msgconv.to_field(np.array(values, np.float32), np.float32))
    msg.header.stamp.sec = draw(st.integers(-2**31, 2**31 - 1))
    msg.header.stamp.nanosec = draw(st.integers(0, 10**9 - 1))
    msg.header.frame_id = draw(TEXT)
    return msg


@SETTINGS
@given(st.one_of(taxel_arrays(), plausible_taxel_arrays()), st.integers(0, 2**16),
       st.integers(0, 255))
def test_taxel_bytes_decode_as_the_message_or_a_user_error(msg, at, byte):
    """Read in place (raw subscriptions) every TaxelArray decodes as rclpy's message
    does; bytes corrupted anywhere are rclpy's message, or a UserError: nothing else."""
    _bytes_decode_as_rclpy(msg, msgconv.taxel_array_from_cdr, msgconv.taxels_from_msg,
                           at, byte)


@st.composite
def plausible_spike_messages(draw):
    """Mostly valid AfferentSpikes (a table of 1-6 units, events inside it)."""
    n, bins, events = draw(st.integers(1, 6)), draw(st.integers(1, 12)), draw(st.integers(0, 6))
    msg = AfferentSpikes(digit=draw(st.sampled_from(["thumb", "finger"])),
                         bin_width_s=draw(st.floats(1e-4, 1e-2)), num_bins=bins)
    msg.header.stamp.sec = draw(st.integers(0, 2**31 - 1))
    msg.header.stamp.nanosec = draw(st.integers(0, 10**9 - 1))
    msg.unit_class = msgconv.to_field(np.array(draw(st.lists(
        st.integers(0, 3), min_size=n, max_size=n)), np.uint8), np.uint8)
    for name in ("unit_x_m", "unit_y_m"):
        setattr(msg, name, msgconv.to_field(np.array(draw(st.lists(
            st.floats(-0.5, 0.5, width=32), min_size=n, max_size=n)), np.float32), np.float32))
    msg.spike_unit = msgconv.to_field(np.array(draw(st.lists(
        st.integers(0, n - 1), min_size=events, max_size=events)), np.uint32), np.uint32)
    msg.spike_bin = msgconv.to_field(np.array(draw(st.lists(
        st.integers(0, bins - 1), min_size=events, max_size=events)), np.uint32), np.uint32)
    return msg


@SETTINGS
@given(st.one_of(spike_messages(), plausible_spike_messages()), st.integers(0, 2**12),
       st.integers(0, 255))
def test_spike_bytes_decode_as_the_message_or_a_user_error(msg, at, byte):
    _bytes_decode_as_rclpy(msg, msgconv.spikes_msg_from_cdr, msgconv.spikes_from_msg,
                           at, byte)


def test_the_properties_can_fail():
    """A decoder that lets NaN through breaks the taxel property (checked by hand)."""
    msg = TaxelArray(digit="thumb", rows=1, cols=1, num_samples=1, pitch_m=1e-3,
                     sample_period_s=1e-3)
    for name in ("normal_n", "shear_x_n", "shear_y_n"):
        setattr(msg, name, msgconv.to_field(np.array([math.nan]), np.float32))
    with pytest.raises(UserError, match="finite"):
        msgconv.taxels_from_msg(msg)
