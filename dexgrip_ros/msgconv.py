"""The one place where messages and the project's core types meet.

Every message type dexgrip defines (and the standard ones it uses) has its
conversion here, ``<kind>_to_msg`` and ``<kind>_from_msg``; nodes, the demo and
tools call these and never take messages apart themselves. ``*_from_msg`` return
validated core values or raise :class:`~dexgrip_ros.errors.UserError` with a
one-line reason (a node logs it and drops the message).

=====================  =========================================================
message                core type
=====================  =========================================================
TaxelArray             :class:`core.sensing.TaxelBlock` (samples, rows, cols)
TaxelGroundTruth       :class:`core.truth.TaxelTruth`
ObjectGroundTruth      :class:`core.truth.ObjectTruth`
AfferentSpikes         ``(digit, core.sensing.UnitTable, afferents.SpikeBlock)``
WrenchStamped          :class:`core.sensing.Wrench`
geometry_msgs/Pose     :class:`core.sensing.Pose`
GripCommand            :class:`core.command.GripCommand` (+ the lockstep tick)
ObjectSpec             :class:`core.objects.ObjectSpec` (needs the material catalogue)
ObjectPercept          :class:`core.sensing.ObjectPercept`
MaterialRecord         :class:`memory.MaterialRecord`
LastObject             :class:`memory.LastObject`
SlipEstimate           :class:`core.estimates.SlipEstimate`
FrictionEstimate       :class:`core.estimates.FrictionEstimate`
GraspState             :class:`core.state.GraspState`
Lift goal              ``(control.api.LiftGoal, core.sensing.ObjectPercept | None)``
Lift result            :class:`control.api.LiftReport` (memory entries not carried)
Lift feedback          a dict (phase, grip_force_n, load_force_n, slip_share)
=====================  =========================================================

Numeric arrays: rosidl's Python messages store sequences as ``array.array``;
:func:`to_field` and :func:`from_field` go through bytes, which avoids a
Python-level loop over every element.

The conversions of the streams published every tick (taxels, wrenches, ground truth,
spikes, slip estimates, grasp state, commands) take an optional ``msg`` to fill instead
of building a new message: a publisher can keep one message and refill it each tick
(:class:`MessageCache`; rclpy serialises a message when it is published, so the next
fill cannot change what was sent). A fill writes every field a new message's
conversion writes; the others (a GripCommand's header) keep their defaults, which
nothing else writes.
"""

from __future__ import annotations

import array
import math
import struct
import weakref
from collections.abc import Mapping

import numpy as np
from builtin_interfaces.msg import Time
from dexgrip_interfaces.msg import AfferentSpikes, ObjectGroundTruth, TaxelArray, TaxelGroundTruth
from dexgrip_interfaces.msg import FrictionEstimate as FrictionEstimateMsg
from dexgrip_interfaces.msg import GripCommand as GripCommandMsg
from dexgrip_interfaces.msg import LastObject as LastObjectMsg
from dexgrip_interfaces.msg import MaterialRecord as MaterialRecordMsg
from dexgrip_interfaces.msg import ObjectPercept as ObjectPerceptMsg
from dexgrip_interfaces.msg import ObjectSpec as ObjectSpecMsg
from dexgrip_interfaces.msg import SlipEstimate as SlipEstimateMsg
from geometry_msgs.msg import Pose as PoseMsg
from geometry_msgs.msg import PoseStamped, WrenchStamped

from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.estimates import FrictionEstimate, SlipEstimate
from dexgrip_ros.core.materials import MU_MAX as MAX_MU_OVERRIDE
from dexgrip_ros.core.materials import Material
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.core.sensing import (
    MAX_SAMPLES,
    ObjectPercept,
    Pose,
    SpikeBlock,
    TaxelBlock,
    UnitTable,
    Wrench,
    check_digit,
    check_grid,
    check_positive,
)
from dexgrip_ros.core.state import GraspState
from dexgrip_ros.core.truth import ObjectTruth, TaxelTruth
from dexgrip_ros.errors import UserError, echo
from dexgrip_ros.memory import LastObject, MaterialRecord

_TYPECODES = {np.dtype(np.float32): "f", np.dtype(np.float64): "d",
              np.dtype(np.uint8): "B", np.dtype(np.uint32): "I", np.dtype(np.int32): "i"}


def to_field(values: np.ndarray, dtype: type) -> array.array:
    """A numpy array as the ``array.array`` a rosidl field of ``dtype`` expects."""
    dt = np.dtype(dtype)
    out = array.array(_TYPECODES[dt])
    # tobytes writes C order from any layout: a strided view is copied once, not twice
    out.frombytes(np.asarray(values, dtype=dt).tobytes())
    return out


def set_time(t: Time, seconds: float) -> Time:
    """Write ``seconds`` into the ``builtin_interfaces/Time`` ``t`` (to the ns); ``t``.

    For a message's own stamp (``msg.header.stamp``): no new Time object.
    """
    # whole seconds first: seconds * 1e9 of a wall-clock time (~1.7e18) is only good
    # to a few hundred ns in float64
    sec = math.floor(seconds)
    nanosec = int(round((seconds - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    t.sec, t.nanosec = int(sec), nanosec
    return t


def to_time(seconds: float) -> Time:
    """Seconds (sim or wall time) as a ``builtin_interfaces/Time``, to the nanosecond."""
    return set_time(Time(), seconds)


class MessageCache:
    """One message per key (a publisher's), refilled on every tick instead of rebuilt.

    ``get(key, cls)`` returns the message made for ``key`` on the first call (``cls()``)
    and the same object after, for the ``*_to_msg(..., msg=...)`` conversions to fill.
    Safe for publishing: rclpy serialises a message inside ``publish``. Never hand a
    cached message to anything that keeps it (a store, a queue, an action's feedback).
    """

    def __init__(self) -> None:
        self._msgs: dict = {}

    def get(self, key, cls):
        msg = self._msgs.get(key)
        if msg is None:
            msg = self._msgs[key] = cls()
        return msg


def seconds(t: Time) -> float:
    """A ``builtin_interfaces/Time`` (e.g. ``header.stamp``) in seconds."""
    return t.sec + t.nanosec * 1e-9


def from_field(values, dtype: type) -> np.ndarray:
    """A rosidl array field (``array.array``, bytes or list) as a numpy array.

    No copy where the field's item size matches ``dtype``.
    """
    dt = np.dtype(dtype)
    if isinstance(values, array.array) and values.itemsize == dt.itemsize:
        return np.frombuffer(values, dtype=dt) if len(values) else np.zeros(0, dt)
    if isinstance(values, (bytes, bytearray)):
        return np.frombuffer(values, dtype=np.uint8).astype(dt, copy=False)
    return np.asarray(values, dtype=dt)


# -- tactile ------------------------------------------------------------------------
def _grid(msg, what: str) -> tuple[int, int, int]:
    n, rows, cols = int(msg.num_samples), int(msg.rows), int(msg.cols)
    check_grid(n, rows, cols, what)
    return n, rows, cols


def _sized(msg, name: str, size: int, dtype: type, what: str) -> np.ndarray:
    values = getattr(msg, name)
    if len(values) != size:
        raise UserError(f"{what}: {name} has {len(values)} values, expected {size}")
    return from_field(values, dtype)


def taxels_to_msg(block: TaxelBlock, msg: TaxelArray | None = None) -> TaxelArray:
    """A taxel block as the TaxelArray the simulator publishes (frame ``<digit>_pad``).

    Fills ``msg`` (every field) if given.
    """
    msg = TaxelArray() if msg is None else msg
    n, rows, cols = block.normal_n.shape
    msg.digit, msg.tick, msg.rows, msg.cols = block.digit, int(block.tick), int(rows), int(cols)
    msg.pitch_m, msg.sample_period_s = float(block.pitch_m), float(block.sample_period_s)
    msg.num_samples = int(n)
    set_time(msg.header.stamp, block.stamp)
    msg.header.frame_id = f"{block.digit}_pad"
    msg.normal_n = to_field(block.normal_n, np.float32)
    msg.shear_x_n = to_field(block.shear_x_n, np.float32)
    msg.shear_y_n = to_field(block.shear_y_n, np.float32)
    return msg


def taxels_from_msg(msg: TaxelArray) -> TaxelBlock:
    """A TaxelArray as a validated :class:`TaxelBlock` (no copy of the force arrays).

    Raises UserError (one line) on a bad grid or sample count, array lengths that
    do not match it, a non-finite value, an unknown digit or a bad pitch/period.
    """
    n, rows, cols = _grid(msg, "TaxelArray")
    shape, size = (n, rows, cols), n * rows * cols
    what = "TaxelArray (num_samples*rows*cols)"
    return TaxelBlock(digit=msg.digit, tick=int(msg.tick), stamp=seconds(msg.header.stamp),
                      pitch_m=msg.pitch_m, sample_period_s=msg.sample_period_s,
                      normal_n=_sized(msg, "normal_n", size, np.float32, what).reshape(shape),
                      shear_x_n=_sized(msg, "shear_x_n", size, np.float32, what).reshape(shape),
                      shear_y_n=_sized(msg, "shear_y_n", size, np.float32, what).reshape(shape))


def taxel_truth_to_msg(truth: TaxelTruth, msg: TaxelGroundTruth | None = None
                       ) -> TaxelGroundTruth:
    """The simulator's contact truth of one pad (``sim/ground_truth/<digit>/taxels``).

    Fills ``msg`` (every field) if given.
    """
    n, rows, cols = truth.contact.shape
    msg = TaxelGroundTruth() if msg is None else msg
    msg.digit, msg.tick, msg.rows, msg.cols = truth.digit, int(truth.tick), rows, cols
    msg.sample_period_s, msg.num_samples = float(truth.sample_period_s), n
    set_time(msg.header.stamp, truth.stamp)
    msg.header.frame_id = f"{truth.digit}_pad"
    msg.contact = to_field(truth.contact, np.uint8)
    msg.slipping = to_field(truth.slipping, np.uint8)
    msg.slip_share = to_field(truth.slip_share, np.float32)
    msg.contact_normal_n = to_field(truth.normal_n, np.float64)
    msg.tangential_x_n = to_field(truth.tangential_n[:, 0], np.float64)
    msg.tangential_y_n = to_field(truth.tangential_n[:, 1], np.float64)
    return msg


def taxel_truth_from_msg(msg: TaxelGroundTruth) -> TaxelTruth:
    """A TaxelGroundTruth as a validated :class:`TaxelTruth` (UserError if malformed)."""
    n, rows, cols = _grid(msg, "TaxelGroundTruth")
    shape, size = (n, rows, cols), n * rows * cols
    what = "TaxelGroundTruth"
    flags = {k: _sized(msg, k, size, np.uint8, what).reshape(shape) for k in
             ("contact", "slipping")}
    for k, v in flags.items():
        if v.size and v.max() > 1:
            raise UserError(f"{what}: {k} flags must be 0 or 1, got {int(v.max())}")
    tangential = np.stack([_sized(msg, "tangential_x_n", n, np.float64, what),
                           _sized(msg, "tangential_y_n", n, np.float64, what)], axis=1)
    return TaxelTruth(digit=msg.digit, tick=int(msg.tick), stamp=seconds(msg.header.stamp),
                      sample_period_s=msg.sample_period_s, contact=flags["contact"] == 1,
                      slipping=flags["slipping"] == 1,
                      slip_share=_sized(msg, "slip_share", n, np.float32, what),
                      normal_n=_sized(msg, "contact_normal_n", n, np.float64, what),
                      tangential_n=tangential)


# -- spikes ---------------------------------------------------------------------------
_UNIT_FIELDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _unit_fields(units: UnitTable) -> tuple[array.array, array.array, array.array]:
    """The unit table's three message fields, converted once per table.

    The table is constant for a population, and every message of the stream carries it.
    """
    fields = _UNIT_FIELDS.get(units)
    if fields is None:
        fields = (to_field(units.unit_class, np.uint8), to_field(units.x_m, np.float32),
                  to_field(units.y_m, np.float32))
        _UNIT_FIELDS[units] = fields
    return fields


def spikes_to_msg(digit: str, units: UnitTable, block,
                  msg: AfferentSpikes | None = None) -> AfferentSpikes:
    """A block of the afferent model's spikes with its population's unit table.

    ``block`` is an :class:`afferents.SpikeBlock`; the message's stamp is its ``t0``.
    Fills ``msg`` (every field) if given.
    """
    check_digit(digit, "AfferentSpikes")
    if block.n_units != len(units):
        raise UserError(f"AfferentSpikes: block has {block.n_units} units, table {len(units)}")
    msg = AfferentSpikes() if msg is None else msg
    msg.digit, msg.bin_width_s, msg.num_bins = digit, float(block.dt), int(block.n_bins)
    set_time(msg.header.stamp, block.t0)
    msg.header.frame_id = f"{digit}_pad"
    msg.unit_class, msg.unit_x_m, msg.unit_y_m = _unit_fields(units)
    msg.spike_unit = to_field(block.unit_index, np.uint32)
    msg.spike_bin = to_field(block.bin_index, np.uint32)
    return msg


#: The last unit table decoded per digit: (the three fields' bytes, the table).
_UNITS_RECEIVED: dict[str, tuple[tuple[bytes, bytes, bytes], UnitTable]] = {}


def _field_bytes(values) -> bytes | None:
    if isinstance(values, array.array):
        return values.tobytes()
    if isinstance(values, (bytes, bytearray)):
        return bytes(values)
    return None


def _received_units(msg: AfferentSpikes, n: int, what: str) -> UnitTable:
    """The message's unit table, decoded and validated once per digit and table.

    Every message of a stream carries the same table: a message whose three fields are
    byte for byte those of the digit's last decoded table gets that same (immutable)
    :class:`UnitTable` back, so the receivers' identity check holds and nothing is
    validated twice. Any other table is decoded and validated in full.
    """
    key = (_field_bytes(msg.unit_class), _field_bytes(msg.unit_x_m),
           _field_bytes(msg.unit_y_m))
    seen = _UNITS_RECEIVED.get(msg.digit)
    if seen is not None and None not in key and seen[0] == key:
        return seen[1]
    cls = from_field(msg.unit_class, np.uint8)
    x = _sized(msg, "unit_x_m", n, np.float32, what)
    y = _sized(msg, "unit_y_m", n, np.float32, what)
    if None in key:
        return UnitTable(cls, x, y)
    # the kept table reads the bytes compared (immutable), not the message's buffers
    units = UnitTable(*(np.frombuffer(b, dtype=a.dtype) for b, a in zip(key, (cls, x, y),
                                                                         strict=True)))
    _UNITS_RECEIVED[msg.digit] = (key, units)
    return units


def spikes_from_msg(msg: AfferentSpikes):
    """AfferentSpikes as ``(digit, UnitTable, SpikeBlock)``.

    UserError if malformed: unit table lengths, spike indices out of the table or the
    bins, a bad bin width or count.
    """
    what = "AfferentSpikes"
    check_digit(msg.digit, what)
    dt = check_positive(msg.bin_width_s, f"{what}: bin_width_s")
    n_bins = int(msg.num_bins)
    if not 1 <= n_bins <= MAX_SAMPLES:
        raise UserError(f"{what}: num_bins must be in [1, {MAX_SAMPLES}], got {n_bins}")
    n = len(msg.unit_class)
    units = _received_units(msg, n, what)
    unit = from_field(msg.spike_unit, np.uint32)
    bins = _sized(msg, "spike_bin", unit.size, np.uint32, what + " (one per spike_unit)")
    if unit.size and (unit.max() >= n or bins.max() >= n_bins):
        raise UserError(f"{what}: spike indices out of range (unit < {n}, bin < {n_bins} "
                        f"expected, got {int(unit.max())}, {int(bins.max())})")
    block = SpikeBlock(unit_index=unit, bin_index=bins, n_bins=n_bins, n_units=n,
                       t0=seconds(msg.header.stamp), dt=dt)
    return msg.digit, units, block


# -- messages read in place from their serialised bytes (raw subscriptions) -----------
# The nodes read every TaxelArray and AfferentSpikes of a tick (afferent, estimator and
# controller nodes): taken raw and read here, each skips rclpy's building of a Python
# message (its header, every field through a property, each array copied twice).
_CDR_LE = b"\x00\x01\x00\x00"      # encapsulation: plain CDR, little endian (XCDR1)
_HOST_LE = np.little_endian
_U32, _U64, _II, _DDI, _DI = (struct.Struct(f) for f in ("<I", "<Q", "<II", "<ddI", "<dI"))
_STAMP = struct.Struct("<iII")       # header.stamp.sec, .nanosec, frame_id's length
_WRENCH, _SLIP = struct.Struct("<6d"), struct.Struct("<dIB")


class _NotPlain(Exception):
    """Bytes the in-place reader does not read: rclpy deserialises them."""


class _Time:
    __slots__ = ("sec", "nanosec")


class _Header:
    __slots__ = ("stamp",)


class _Cdr:
    """Reads a CDR byte string field by field (alignment relative to the encapsulation)."""

    __slots__ = ("raw", "o", "end")

    def __init__(self, raw) -> None:
        if not _HOST_LE or raw[:4] != _CDR_LE:
            raise _NotPlain
        self.raw, self.o, self.end = raw, 4, len(raw)

    def take(self, fmt: struct.Struct, align: int) -> tuple:
        """The next consecutive fields of ``fmt``, the first aligned to ``align`` bytes."""
        o = self.o + (-(self.o - 4) % align)
        if o + fmt.size > self.end:
            raise _NotPlain
        self.o = o + fmt.size
        return fmt.unpack_from(self.raw, o)

    def header(self) -> _Header:
        """std_msgs/Header: the stamp (its ``frame_id`` is skipped: no conversion reads it)."""
        sec, nanosec, n = self.take(_STAMP, 4)
        if n == 0 or self.o + n > self.end:
            raise _NotPlain
        self.o += n
        h, t = _Header(), _Time()
        t.sec, t.nanosec = sec, nanosec
        h.stamp = t
        return h

    def string(self) -> str:
        """A string as rclpy reads it, for plain ASCII without NUL (else _NotPlain)."""
        (n,) = self.take(_U32, 4)
        o, end = self.o, self.o + n
        if n == 0 or end > self.end or self.raw[end - 1] != 0:
            raise _NotPlain
        text = self.raw[o:end - 1]
        if not text.isascii() or 0 in text:
            raise _NotPlain
        self.o = end
        return text.decode("ascii")

    def sequence(self, itemsize: int) -> tuple[int, int]:
        """(offset, count) of a sequence of ``itemsize``-byte numbers; skipped over."""
        (n,) = self.take(_U32, 4)
        o = self.o          # 4-aligned after the length: items of 1 or 4 bytes only
        if o + n * itemsize > self.end:
            raise _NotPlain
        self.o = o + n * itemsize
        return o, n

    def done(self) -> None:
        if self.o != self.end:
            raise _NotPlain


class TaxelArrayView:
    """A TaxelArray's fields read from its CDR bytes (:func:`taxel_array_from_cdr`).

    Read like the message by :func:`taxels_from_msg` and the nodes: ``header.stamp``
    (``sec``, ``nanosec``; no ``frame_id``), ``tick``, ``digit``, ``rows``, ``cols``,
    ``pitch_m``, ``sample_period_s``, ``num_samples`` and the three force fields as
    float32 numpy arrays over one writable copy of the bytes.
    """

    __slots__ = ("header", "tick", "digit", "rows", "cols", "pitch_m", "sample_period_s",
                 "num_samples", "normal_n", "shear_x_n", "shear_y_n")


class AfferentSpikesView:
    """An AfferentSpikes' fields read from its CDR bytes (:func:`spikes_msg_from_cdr`).

    ``header.stamp``, ``digit``, ``bin_width_s``, ``num_bins`` and the five arrays as
    the ``array.array`` objects rclpy makes (``B``, ``f``, ``f``, ``I``, ``I``).
    """

    __slots__ = ("header", "digit", "bin_width_s", "num_bins", "unit_class", "unit_x_m",
                 "unit_y_m", "spike_unit", "spike_bin")


class _Vector3:
    __slots__ = ("x", "y", "z")


class _Wrench:
    __slots__ = ("force", "torque")


class WrenchStampedView:
    """A WrenchStamped read from its CDR bytes (:func:`wrench_msg_from_cdr`).

    ``header.stamp`` and ``wrench`` (``force``, ``torque``: ``x``, ``y``, ``z``), as
    :func:`wrench_from_msg` reads them.
    """

    __slots__ = ("header", "wrench")


class SlipEstimateView:
    """A SlipEstimate's fields read from its CDR bytes (:func:`slip_msg_from_cdr`)."""

    __slots__ = ("header", "tick", "digit", "slip_share", "contact_taxels", "onset")


def _wrench_view(raw) -> WrenchStampedView:
    r, v = _Cdr(raw), WrenchStampedView()
    v.header = r.header()
    values = r.take(_WRENCH, 8)
    r.done()
    v.wrench, f, t = _Wrench(), _Vector3(), _Vector3()
    f.x, f.y, f.z, t.x, t.y, t.z = values
    v.wrench.force, v.wrench.torque = f, t
    return v


def _slip_view(raw) -> SlipEstimateView:
    r, v = _Cdr(raw), SlipEstimateView()
    v.header = r.header()
    (v.tick,), v.digit = r.take(_U64, 8), r.string()
    v.slip_share, v.contact_taxels, onset = r.take(_SLIP, 8)
    r.done()
    if onset > 1:               # rclpy refuses a bool byte other than 0 or 1
        raise _NotPlain
    v.onset = onset == 1
    return v


def _taxel_view(raw) -> TaxelArrayView:
    r, v = _Cdr(raw), TaxelArrayView()
    v.header = r.header()
    (v.tick,), v.digit = r.take(_U64, 8), r.string()
    v.rows, v.cols = r.take(_II, 4)
    v.pitch_m, v.sample_period_s, v.num_samples = r.take(_DDI, 8)
    spans = [r.sequence(4) for _ in range(3)]
    r.done()
    buf = bytearray(raw)      # writable, as rclpy's own message arrays are
    v.normal_n, v.shear_x_n, v.shear_y_n = (np.frombuffer(buf, np.float32, n, o)
                                            for o, n in spans)
    return v


def _array(raw, typecode: str, span: tuple[int, int], itemsize: int) -> array.array:
    o, n = span
    return array.array(typecode, raw[o:o + n * itemsize])


def _spikes_view(raw) -> AfferentSpikesView:
    r, v = _Cdr(raw), AfferentSpikesView()
    v.header, v.digit = r.header(), r.string()
    v.bin_width_s, v.num_bins = r.take(_DI, 8)
    spans = [r.sequence(size) for size in (1, 4, 4, 4, 4)]
    r.done()
    v.unit_class, v.unit_x_m, v.unit_y_m, v.spike_unit, v.spike_bin = (
        _array(raw, code, span, size)
        for code, size, span in zip("BffII", (1, 4, 4, 4, 4), spans, strict=True))
    return v


def _from_cdr(raw, read, msg_type, name: str):
    try:
        return read(raw)
    except (_NotPlain, struct.error):
        pass
    from rclpy.serialization import deserialize_message

    try:
        return deserialize_message(raw, msg_type)
    except Exception as exc:   # noqa: BLE001 - rclpy raises its own error types
        raise UserError(f"{name}: not a serialised {name} ({type(exc).__name__}, "
                        f"{len(raw)} bytes)") from None


def taxel_array_from_cdr(raw) -> TaxelArray | TaxelArrayView:
    """A raw subscription's serialised TaxelArray, read for :func:`taxels_from_msg`.

    The plain layout (little-endian CDR, ASCII digit, field lengths that add up to the
    bytes) is read in place (:class:`TaxelArrayView`); anything else is deserialised by
    rclpy into the message itself, so every input reads as the typed subscription read
    it. Bytes rclpy cannot deserialise either are a UserError. Nothing is validated
    here: :func:`taxels_from_msg` checks the result as it checks a message.
    """
    return _from_cdr(raw, _taxel_view, TaxelArray, "TaxelArray")


def wrench_msg_from_cdr(raw) -> WrenchStamped | WrenchStampedView:
    """A raw subscription's serialised WrenchStamped, read for :func:`wrench_from_msg`.

    As :func:`taxel_array_from_cdr`: in place, or through rclpy.
    """
    return _from_cdr(raw, _wrench_view, WrenchStamped, "WrenchStamped")


def slip_msg_from_cdr(raw) -> SlipEstimateMsg | SlipEstimateView:
    """A raw subscription's serialised SlipEstimate, read for :func:`slip_from_msg`.

    As :func:`taxel_array_from_cdr`: in place, or through rclpy.
    """
    return _from_cdr(raw, _slip_view, SlipEstimateMsg, "SlipEstimate")


def spikes_msg_from_cdr(raw) -> AfferentSpikes | AfferentSpikesView:
    """A raw subscription's serialised AfferentSpikes, read for :func:`spikes_from_msg`.

    As :func:`taxel_array_from_cdr`: the plain layout in place
    (:class:`AfferentSpikesView`), anything else through rclpy; validated by
    :func:`spikes_from_msg` as a message is.
    """
    return _from_cdr(raw, _spikes_view, AfferentSpikes, "AfferentSpikes")


# -- wrench, pose, object truth -------------------------------------------------------
def wrench_to_msg(w: Wrench, stamp: float, frame_id: str = "world",
                  msg: WrenchStamped | None = None) -> WrenchStamped:
    """A fingertip wrench (force of the object on the digit) as WrenchStamped.

    Fills ``msg`` (every field) if given.
    """
    msg = WrenchStamped() if msg is None else msg
    set_time(msg.header.stamp, stamp)
    msg.header.frame_id = frame_id
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = (float(x) for x in w.force)
    t.x, t.y, t.z = (float(x) for x in w.torque)
    return msg


def wrench_from_msg(msg: WrenchStamped) -> Wrench:
    """WrenchStamped as a validated :class:`Wrench` (UserError on NaN/inf)."""
    f, t = msg.wrench.force, msg.wrench.torque
    return Wrench(np.array((f.x, f.y, f.z)), np.array((t.x, t.y, t.z)))


def pose_to_msg(pose: Pose, msg: PoseMsg | None = None) -> PoseMsg:
    """A pose as geometry_msgs/Pose (quaternion x, y, z, w).

    Fills ``msg`` if given (the pose inside a larger message: one construction less).
    """
    msg = PoseMsg() if msg is None else msg
    p, o = msg.position, msg.orientation
    p.x, p.y, p.z = (float(x) for x in pose.position)
    o.x, o.y, o.z, o.w = (float(x) for x in pose.orientation)
    return msg


def pose_from_msg(msg: PoseMsg | PoseStamped) -> Pose:
    """geometry_msgs/Pose (or PoseStamped) as a validated :class:`Pose`."""
    if isinstance(msg, PoseStamped):
        msg = msg.pose
    p, o = msg.position, msg.orientation
    return Pose(np.array((p.x, p.y, p.z)), np.array((o.x, o.y, o.z, o.w)))


def object_truth_to_msg(truth: ObjectTruth, msg: ObjectGroundTruth | None = None
                        ) -> ObjectGroundTruth:
    """The object's ground truth as ObjectGroundTruth (``sim/ground_truth/object``).

    Fills ``msg`` (every field) if given.
    """
    msg = ObjectGroundTruth() if msg is None else msg
    msg.tick, msg.table_contact = int(truth.tick), bool(truth.table_contact)
    msg.table_normal_n, msg.mass_kg = float(truth.table_normal_n), float(truth.mass_kg)
    set_time(msg.header.stamp, truth.stamp)
    msg.header.frame_id = "world"
    pose_to_msg(truth.pose, msg.pose)
    for d in DIGITS:
        setattr(msg, f"mu_static_{d}", float(truth.mu_static[d]))
        setattr(msg, f"mu_dynamic_{d}", float(truth.mu_dynamic[d]))
    return msg


def object_truth_from_msg(msg: ObjectGroundTruth) -> ObjectTruth:
    """ObjectGroundTruth as a validated :class:`ObjectTruth`."""
    return ObjectTruth(tick=int(msg.tick), stamp=seconds(msg.header.stamp),
                       pose=pose_from_msg(msg.pose), table_contact=msg.table_contact,
                       table_normal_n=msg.table_normal_n,
                       mu_static={d: getattr(msg, f"mu_static_{d}") for d in DIGITS},
                       mu_dynamic={d: getattr(msg, f"mu_dynamic_{d}") for d in DIGITS},
                       mass_kg=msg.mass_kg)


# -- commands, objects, vision ---------------------------------------------------------
def command_from_msg(msg: GripCommandMsg) -> GripCommand:
    """GripCommand message → validated core command (UserError on NaN, range, ...).

    The message's ``tick`` is the lockstep handshake's, read by the simulator itself.
    """
    v = msg.arm_velocity_mps
    return GripCommand(grip_force_n=msg.grip_force_n, load_force_thumb_n=msg.load_force_thumb_n,
                       load_force_finger_n=msg.load_force_finger_n,
                       arm_velocity_mps=(v.x, v.y, v.z)).validate()


def command_to_msg(cmd: GripCommand, tick: int, msg: GripCommandMsg | None = None
                   ) -> GripCommandMsg:
    """A core command for lockstep tick ``tick`` as the message (validated first).

    Fills ``msg`` (every field) if given; on a UserError it is left untouched.
    """
    cmd.validate()
    if int(tick) < 0:
        raise UserError(f"GripCommand: tick must be >= 0, got {tick}")
    msg = GripCommandMsg() if msg is None else msg
    msg.tick, msg.grip_force_n = int(tick), float(cmd.grip_force_n)
    msg.load_force_thumb_n = float(cmd.load_force_thumb_n)
    msg.load_force_finger_n = float(cmd.load_force_finger_n)
    v = msg.arm_velocity_mps
    v.x, v.y, v.z = (float(x) for x in cmd.arm_velocity_mps)
    return msg


def _face_material(name: str, mu_override: float, materials: Mapping[str, Material],
                   what: str) -> Material:
    """A catalogue material, with its friction overridden when ``mu_override`` != 0."""
    if name not in materials:
        known = ", ".join(sorted(materials))
        raise UserError(f"unknown material {echo(name)} (known: {known})")
    material = materials[name]
    if mu_override != 0.0:
        # Looks like the catalogue material (same name for vision) but has another friction.
        if not (math.isfinite(mu_override) and 0.0 < mu_override <= MAX_MU_OVERRIDE):
            raise UserError(f"{what} must be in (0, {MAX_MU_OVERRIDE:g}] (or 0 for none), "
                            f"got {mu_override}")
        ratio = material.mu_dynamic / material.mu_static
        material = Material(material.name, mu_override, mu_override * ratio,
                            material.density_kg_m3, f"{material.source} (mu overridden)")
    return material


def spec_from_msg(msg: ObjectSpecMsg, materials: Mapping[str, Material]) -> ObjectSpec:
    """ResetScene's ObjectSpec message → validated core spec (SpecError/UserError).

    The finger face has its own material when ``material_finger`` (and/or
    ``mu_override_finger``) is set; otherwise both faces are ``material``.
    """
    material = _face_material(msg.material, msg.mu_override, materials, "mu_override")
    finger = None
    if msg.material_finger or msg.mu_override_finger != 0.0:
        finger = _face_material(msg.material_finger or msg.material, msg.mu_override_finger,
                                materials, "mu_override_finger")
    d = {"material": material, "material_finger": finger,
         "size_m": (msg.size_m.x, msg.size_m.y, msg.size_m.z),
         "surface_angle_deg": math.degrees(msg.surface_angle_rad),
         "com_offset_m": (msg.com_offset_m.x, msg.com_offset_m.y, msg.com_offset_m.z),
         "visual_id": msg.visual_id or material.name}
    if msg.mass_kg == 0.0:
        d["mass_kg"], d["density_kg_m3"] = None, material.density_kg_m3
    else:
        d["mass_kg"] = msg.mass_kg  # negative or NaN: rejected by the spec's validation
    return ObjectSpec.from_dict(d, materials)


def _override_of(m: Material, materials: Mapping[str, Material], what: str) -> float:
    if m.name not in materials:
        raise UserError(f"spec_to_msg: {what} '{m.name}' is not in the catalogue "
                        f"(known: {', '.join(sorted(materials))})")
    catalogue = materials[m.name]
    return 0.0 if m.mu_static == catalogue.mu_static else float(m.mu_static)


def spec_to_msg(spec: ObjectSpec, materials: Mapping[str, Material]) -> ObjectSpecMsg:
    """A core spec as the ObjectSpec message that :func:`spec_from_msg` turns back into it.

    The message names catalogue materials (friction other than the catalogue's goes in
    ``mu_override`` / ``mu_override_finger``); a finger face of another material goes in
    ``material_finger``. A material not in ``materials`` is a UserError. The spec's
    ``name`` is not carried.
    """
    spec.validate()
    m = spec.material
    override = _override_of(m, materials, "material")
    catalogue = materials[m.name]
    by_density = spec.mass_kg is None and spec.density_kg_m3 in (None, catalogue.density_kg_m3)
    msg = ObjectSpecMsg(visual_id=spec.visual_id, material=m.name,
                        mass_kg=0.0 if by_density else float(spec.mass),
                        surface_angle_rad=math.radians(spec.surface_angle_deg),
                        mu_override=override)
    f = spec.material_finger
    if f is not None and f != m:
        msg.mu_override_finger = _override_of(f, materials, "material_finger")
        if f.name != m.name:
            msg.material_finger = f.name
        elif msg.mu_override_finger == 0.0:
            # the catalogue's own friction on the finger, another one on the thumb
            msg.material_finger = f.name
            msg.mu_override_finger = float(f.mu_static)
    msg.size_m.x, msg.size_m.y, msg.size_m.z = (float(s) for s in spec.size_m)
    msg.com_offset_m.x, msg.com_offset_m.y, msg.com_offset_m.z = (
        float(c) for c in spec.com_offset_m)
    return msg


def percept_to_msg(p: ObjectPercept, stamp: float) -> ObjectPerceptMsg:
    """What vision reports, as ObjectPercept (frame ``world``)."""
    msg = ObjectPerceptMsg(visual_id=p.visual_id, material=p.material,
                           surface_angle_rad=float(p.surface_angle_rad))
    msg.header.stamp, msg.header.frame_id = to_time(stamp), "world"
    msg.size_m.x, msg.size_m.y, msg.size_m.z = p.size_m
    msg.position_m.x, msg.position_m.y, msg.position_m.z = p.position_m
    return msg


def percept_from_msg(msg: ObjectPerceptMsg) -> ObjectPercept:
    """ObjectPercept message as the validated core percept."""
    s, c = msg.size_m, msg.position_m
    return ObjectPercept(visual_id=msg.visual_id, material=msg.material,
                         size_m=(s.x, s.y, s.z), surface_angle_rad=msg.surface_angle_rad,
                         position_m=(c.x, c.y, c.z))


# -- memory ----------------------------------------------------------------------------
def record_to_msg(rec: MaterialRecord) -> MaterialRecordMsg:
    """Long-term memory record → message."""
    return MaterialRecordMsg(material=rec.material, density_kg_m3=float(rec.density_kg_m3),
                             force_ratio=float(rec.force_ratio), friction=float(rec.friction),
                             lift_count=int(rec.lift_count), last_update=to_time(rec.last_update))


def record_from_msg(msg: MaterialRecordMsg) -> MaterialRecord:
    """Message → long-term memory record (validated by the store)."""
    return MaterialRecord(material=msg.material, density_kg_m3=msg.density_kg_m3,
                          force_ratio=msg.force_ratio, friction=msg.friction,
                          lift_count=msg.lift_count, last_update=seconds(msg.last_update))


def last_object_to_msg(obj: LastObject) -> LastObjectMsg:
    """Short-term memory → message."""
    return LastObjectMsg(visual_id=obj.visual_id, material=obj.material,
                         force_ratio_thumb=float(obj.force_ratio_thumb),
                         force_ratio_finger=float(obj.force_ratio_finger),
                         weight_n=float(obj.weight_n), stamp=to_time(obj.stamp))


def last_object_from_msg(msg: LastObjectMsg) -> LastObject:
    """Message → short-term memory (validated by the store; the store sets the stamp)."""
    return LastObject(visual_id=msg.visual_id, material=msg.material,
                      force_ratio_thumb=msg.force_ratio_thumb,
                      force_ratio_finger=msg.force_ratio_finger, weight_n=msg.weight_n,
                      stamp=seconds(msg.stamp))


# -- estimates -------------------------------------------------------------------------
def slip_to_msg(est: SlipEstimate, msg: SlipEstimateMsg | None = None) -> SlipEstimateMsg:
    """A digit's slip estimate of one tick → SlipEstimate (fills ``msg`` if given)."""
    msg = SlipEstimateMsg() if msg is None else msg
    msg.tick, msg.digit, msg.slip_share = int(est.tick), est.digit, float(est.share)
    msg.contact_taxels, msg.onset = int(est.contact_taxels), bool(est.onset)
    set_time(msg.header.stamp, est.stamp)
    msg.header.frame_id = f"{est.digit}_pad"
    return msg


def slip_from_msg(msg: SlipEstimateMsg) -> SlipEstimate:
    """SlipEstimate → core value (UserError if out of range)."""
    return SlipEstimate(digit=msg.digit, tick=int(msg.tick), stamp=seconds(msg.header.stamp),
                        share=float(msg.slip_share), contact_taxels=int(msg.contact_taxels),
                        onset=bool(msg.onset))


def friction_to_msg(est: FrictionEstimate, mu_memory: float = math.nan,
                    mu_fused: float | None = None) -> FrictionEstimateMsg:
    """A digit's friction estimate → FrictionEstimate.

    ``force_ratio`` is the slip ratio 1/mu; the estimator knows no memory, so
    ``mu_memory`` defaults to NaN and ``mu_fused`` to the estimate itself (the
    controller fuses, thesis Alg. 2, and reports the result in GraspState).
    """
    msg = FrictionEstimateMsg(tick=int(est.tick), digit=est.digit, mu=float(est.mu),
                              force_ratio=1.0 / float(est.mu), mu_memory=float(mu_memory),
                              mu_fused=float(est.mu if mu_fused is None else mu_fused))
    msg.header.stamp, msg.header.frame_id = to_time(est.stamp), f"{est.digit}_pad"
    return msg


def friction_from_msg(msg: FrictionEstimateMsg) -> FrictionEstimate:
    """FrictionEstimate → core value (the network's mu; UserError if out of range)."""
    return FrictionEstimate(digit=msg.digit, tick=int(msg.tick), stamp=seconds(msg.header.stamp),
                            mu=float(msg.mu))


# -- grasp state, the Lift action -------------------------------------------------------
def grasp_state_to_msg(state: GraspState, msg=None):
    """Grasp state → GraspState message (fills ``msg`` if given; no frame id)."""
    if msg is None:
        from dexgrip_interfaces.msg import GraspState as GraspStateMsg

        msg = GraspStateMsg()
    msg.tick, msg.phase, msg.grip_force_n = int(state.tick), state.phase, float(state.grip_force_n)
    msg.load_force_thumb_n = float(state.load_force_n[0])
    msg.load_force_finger_n = float(state.load_force_n[1])
    msg.force_ratio_thumb = float(state.force_ratio[0])
    msg.force_ratio_finger = float(state.force_ratio[1])
    msg.estimated_weight_n = float(state.estimated_weight_n)
    msg.events = list(state.events)
    set_time(msg.header.stamp, state.stamp)
    msg.header.frame_id = ""
    return msg


def grasp_state_from_msg(msg) -> GraspState:
    """GraspState message → validated grasp state."""
    return GraspState(tick=int(msg.tick), stamp=seconds(msg.header.stamp), phase=msg.phase,
                      grip_force_n=msg.grip_force_n,
                      load_force_n=(msg.load_force_thumb_n, msg.load_force_finger_n),
                      force_ratio=(msg.force_ratio_thumb, msg.force_ratio_finger),
                      estimated_weight_n=msg.estimated_weight_n, events=tuple(msg.events))


def lift_goal_to_msg(goal, percept: ObjectPercept | None = None, stamp: float = 0.0):
    """A LiftGoal (and the percept, None: the controller uses vision's latest) → Lift goal."""
    from dexgrip_interfaces.action import Lift

    msg = Lift.Goal(target_height_m=float(goal.target_height_m),
                    hold_duration_s=float(goal.hold_duration_s))
    msg.destination_m.x, msg.destination_m.y = (float(v) for v in goal.destination_m)
    if percept is not None:
        msg.percept = percept_to_msg(percept, stamp)
    return msg


def lift_goal_from_msg(msg):
    """Lift goal → ``(LiftGoal, percept or None)``, validated (UserError with the reason).

    An empty ``percept.visual_id`` means no percept in the goal (None).
    """
    from dexgrip_ros.control.api import LiftGoal

    d = msg.destination_m
    if d.z != 0.0:
        raise UserError(f"destination_m.z must be 0 (the hold moves horizontally), got {d.z!r}")
    goal = LiftGoal(target_height_m=msg.target_height_m, hold_duration_s=msg.hold_duration_s,
                    destination_m=(d.x, d.y)).validate()
    percept = percept_from_msg(msg.percept) if msg.percept.visual_id else None
    return goal, percept


_REPORT_FLOATS = ("duration_s", "time_to_liftoff_s", "peak_grip_force_n", "max_slip_share",
                  "estimated_weight_n")


def lift_result_to_msg(report):
    """A LiftReport → Lift result (``metrics`` as JSON; memory entries are not carried)."""
    import json

    from dexgrip_interfaces.action import Lift

    res = Lift.Result(success=report.success, outcome=report.outcome, reason=report.reason,
                      lifted=bool(report.lifted), dropped=report.outcome == "dropped",
                      released=bool(report.released), slip_events=int(report.slip_events),
                      friction_thumb=float(report.friction[0]),
                      friction_finger=float(report.friction[1]), phases=list(report.phases),
                      metrics_json=json.dumps(report.metrics, sort_keys=True, default=float))
    for name in _REPORT_FLOATS:
        setattr(res, name, float(getattr(report, name)))
    return res


def lift_result_from_msg(res):
    """Lift result → LiftReport (UserError on metrics_json that is not a JSON object)."""
    import json

    from dexgrip_ros.control.api import LiftReport

    try:
        metrics = json.loads(res.metrics_json) if res.metrics_json else {}
    except ValueError as exc:
        raise UserError(f"Lift result: metrics_json is not JSON: {exc}") from None
    if not isinstance(metrics, dict):
        raise UserError("Lift result: metrics_json must be a JSON object")
    return LiftReport(outcome=res.outcome, reason=res.reason, lifted=res.lifted,
                      released=res.released, slip_events=int(res.slip_events),
                      friction=(res.friction_thumb, res.friction_finger),
                      phases=list(res.phases), metrics=metrics,
                      **{n: getattr(res, n) for n in _REPORT_FLOATS})


def lift_feedback_to_msg(phase: str, grip_force_n: float, load_force_n: float,
                         slip_share: float):
    """The Lift action's feedback of one tick."""
    from dexgrip_interfaces.action import Lift

    return Lift.Feedback(phase=phase, grip_force_n=float(grip_force_n),
                         load_force_n=float(load_force_n), slip_share=float(slip_share))


def lift_feedback_from_msg(msg) -> dict:
    """Lift feedback → ``{phase, grip_force_n, load_force_n, slip_share}``."""
    return {"phase": msg.phase, "grip_force_n": msg.grip_force_n,
            "load_force_n": msg.load_force_n, "slip_share": msg.slip_share}
