"""What the hand's sensors report, as plain arrays (no ROS): the shared core types.

- :class:`TaxelBlock`  one fingertip pad's taxel forces for consecutive samples,
  ``(samples, rows, cols)``: what a tactile sensor measures, nothing more (a real
  sensor only infers contact and slip, so neither is here; the simulator's answer
  is :class:`dexgrip_ros.core.truth.TaxelTruth`)
- :class:`UnitTable`   the afferent population of one digit (class and receptive
  field centre of every unit), the table every spike message carries
- :class:`SpikeBlock`  the spikes of one processed block, as sparse (unit, bin) events:
  what an afferent population emits and the estimators read (here, not beside the
  afferent model, so reading a spike message never imports the model's scipy and
  numba: that import, 2-9 s on a busy machine, once stalled a freshly started
  estimator node's first callback long enough to lose replayed messages)
- :class:`Wrench`      a fingertip's contact force and torque
- :class:`Pose`        a position and an orientation quaternion
- :class:`ObjectPercept` what vision reports about the object to grasp

Estimators, controllers, the afferent model and the simulator exchange these;
:mod:`dexgrip_ros.msgconv` is the one place that turns them into messages and back.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.errors import UserError, finite_number

#: Largest taxel grid side accepted from a message: the skin model's own limit
#: (``SkinConfig.validate``, 64 x 64), so any grid the simulator makes passes.
MAX_GRID = 64
#: Most samples accepted in one block: ten times the simulator's largest
#: ``samples_per_tick`` (1000); a bound, so a corrupt count cannot allocate gigabytes.
MAX_SAMPLES = 10_000


def check_digit(digit: str, what: str) -> str:
    """``digit`` if it names one of :data:`DIGITS`, else a UserError."""
    if digit not in DIGITS:
        raise UserError(f"{what}: digit must be one of {', '.join(DIGITS)}, got {digit!r}")
    return digit


def check_grid(samples: int, rows: int, cols: int, what: str) -> None:
    """Sample count and grid within ``[1, MAX_SAMPLES]`` and ``[1, MAX_GRID]``."""
    if not (1 <= samples <= MAX_SAMPLES and 1 <= rows <= MAX_GRID and 1 <= cols <= MAX_GRID):
        raise UserError(f"{what}: samples x rows x cols must be in [1, {MAX_SAMPLES}] x "
                        f"[1, {MAX_GRID}] x [1, {MAX_GRID}], got {samples} x {rows} x {cols}")


def check_positive(value: float, what: str) -> float:
    """``value`` as a finite float > 0, else a UserError."""
    v = finite_number(value, what)
    if v <= 0.0:
        raise UserError(f"{what} must be > 0, got {v:g}")
    return v


def check_stream(what: str, digit: str, tick: int, stamp: float,
                 sample_period_s: float, grid: np.ndarray) -> tuple[int, int, int]:
    """Check the common part of a per-digit block; return its (samples, rows, cols).

    Digit, tick >= 0, finite stamp, period > 0, and ``grid`` (its first array) of
    shape ``(samples, rows, cols)`` within bounds.
    """
    check_digit(digit, what)
    if int(tick) < 0:
        raise UserError(f"{what}: tick must be >= 0, got {tick}")
    finite_number(stamp, f"{what}: stamp")
    check_positive(sample_period_s, f"{what}: sample_period_s")
    shape = np.shape(grid)
    if len(shape) != 3:
        raise UserError(f"{what}: arrays must be (samples, rows, cols), got shape {shape}")
    check_grid(*shape, what)
    return shape


def check_finite(values: np.ndarray, what: str) -> None:
    """Every entry finite, else a UserError naming the first bad one."""
    ok = np.isfinite(values)
    if not ok.all():
        i = np.unravel_index(int(np.argmin(ok)), values.shape)
        raise UserError(f"{what} must be finite, got {values[i]} at index {tuple(map(int, i))}")


@dataclass(frozen=True)
class TaxelBlock:
    """Taxel forces of one digit's pad for ``samples`` consecutive samples.

    Arrays are float32 of shape ``(samples, rows, cols)``, forces in N the object
    exerts on each taxel in the pad frame (x along the columns = up the grip face,
    y along the rows, z the pad's outward normal; ``docs/SIM.md``): ``normal_n``
    (compressive positive, with sensor noise), ``shear_x_n``, ``shear_y_n``.
    ``stamp`` is the time of the first sample (s), ``sample_period_s`` the time
    between samples, ``pitch_m`` the taxel spacing, ``tick`` the control tick.

    Validated on construction (shapes, grid bounds, finite values): a block that
    exists is well formed. The arrays are not copied; do not change them after.
    """

    digit: str
    tick: int
    stamp: float
    pitch_m: float
    sample_period_s: float
    normal_n: np.ndarray
    shear_x_n: np.ndarray
    shear_y_n: np.ndarray

    def __post_init__(self) -> None:
        shape = check_stream("taxel block", self.digit, self.tick, self.stamp,
                             self.sample_period_s, self.normal_n)
        check_positive(self.pitch_m, "taxel block: pitch_m")
        for name in ("normal_n", "shear_x_n", "shear_y_n"):
            a = np.asarray(getattr(self, name), dtype=np.float32)
            if a.shape != shape:
                raise UserError(f"taxel block: {name} has shape {a.shape}, normal_n {shape}")
            check_finite(a, f"taxel block: {name}")
            object.__setattr__(self, name, a)

    @property
    def samples(self) -> int:
        return int(self.normal_n.shape[0])

    @property
    def rows(self) -> int:
        return int(self.normal_n.shape[1])

    @property
    def cols(self) -> int:
        return int(self.normal_n.shape[2])


#: The afferent class codes a unit table and a spike message carry (the afferent model,
#: the estimators and the controllers share them; here so that naming a class does not
#: import the model's scipy and numba)
FA_I, SA_I, FA_II, SA_II = 0, 1, 2, 3
CLASS_NAMES: dict[int, str] = {FA_I: "FA_I", SA_I: "SA_I", FA_II: "FA_II", SA_II: "SA_II"}


@dataclass(frozen=True, eq=False)   # compared (and hashed) by identity: one per population
class UnitTable:
    """The afferent units of one digit, one entry per unit in the population's order.

    ``unit_class``: class code (``afferents.params``: FA_I = 0, SA_I = 1, FA_II = 2,
    SA_II = 3), uint8; ``x_m``, ``y_m``: receptive-field centre on the pad (m), float32.
    """

    unit_class: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray

    def __post_init__(self) -> None:
        cls = np.asarray(self.unit_class)
        n = cls.size
        if cls.ndim != 1 or n < 1:
            raise UserError(f"unit table: needs at least one unit, got shape {cls.shape}")
        if cls.min() < 0 or cls.max() > 3:
            raise UserError(f"unit table: class codes must be 0..3, got {int(cls.max())}")
        object.__setattr__(self, "unit_class", cls.astype(np.uint8, copy=False))
        for name in ("x_m", "y_m"):
            a = np.asarray(getattr(self, name), dtype=np.float32)
            if a.shape != (n,):
                raise UserError(f"unit table: {name} has {a.size} entries, expected {n}")
            check_finite(a, f"unit table: {name}")
            object.__setattr__(self, name, a)

    @classmethod
    def from_units(cls, units: np.ndarray) -> UnitTable:
        """From :attr:`dexgrip_ros.afferents.AfferentPopulation.units`."""
        return cls(units["cls"], units["x_m"], units["y_m"])

    def __len__(self) -> int:
        return int(self.unit_class.size)


@dataclass(frozen=True)
class SpikeBlock:
    """Spikes of one processed block, as sparse (unit, bin) events.

    ``unit_index[k]`` fired in bin ``bin_index[k]`` (0-based within the block,
    bin ``i`` is the sample at time ``t0 + i*dt``); events are sorted by bin,
    then unit.
    """

    unit_index: np.ndarray
    bin_index: np.ndarray
    n_bins: int
    n_units: int
    t0: float
    dt: float

    def dense(self) -> np.ndarray:
        """Bool matrix [n_bins, n_units]."""
        out = np.zeros((self.n_bins, self.n_units), dtype=bool)
        out[self.bin_index, self.unit_index] = True
        return out

    def counts(self) -> np.ndarray:
        """Spike count per unit in this block."""
        return np.bincount(self.unit_index, minlength=self.n_units)

    def times(self) -> np.ndarray:
        """Spike times (s)."""
        return self.t0 + self.bin_index * self.dt

    def __len__(self) -> int:
        return int(self.unit_index.size)


@dataclass(frozen=True)
class Wrench:
    """Force (N) and torque (N m) the object exerts on a digit.

    World frame, the torque about the pad's sphere centre; float64 arrays of 3.
    """

    force: np.ndarray
    torque: np.ndarray

    def __post_init__(self) -> None:
        for name in ("force", "torque"):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != (3,):
                raise UserError(f"wrench: {name} must be 3 numbers, got shape {a.shape}")
            check_finite(a, f"wrench: {name}")
            object.__setattr__(self, name, a)


@dataclass(frozen=True)
class Pose:
    """A position (m, 3) and an orientation as a unit quaternion (x, y, z, w)."""

    position: np.ndarray
    orientation: np.ndarray

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=np.float64)
        q = np.asarray(self.orientation, dtype=np.float64)
        if p.shape != (3,) or q.shape != (4,):
            raise UserError(f"pose: position must be 3 and orientation 4 numbers, got "
                            f"{p.shape} and {q.shape}")
        check_finite(p, "pose: position")
        check_finite(q, "pose: orientation")
        if abs(float(q @ q) - 1.0) > 1e-3:
            raise UserError(f"pose: orientation must be a unit quaternion, got norm "
                            f"{float(np.sqrt(q @ q)):.6g}")
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "orientation", q)


@dataclass(frozen=True)
class ObjectPercept:
    """What vision reports about the object to grasp.

    Appearance class, recognised material (or "unknown"), bounding-box size (m, 3),
    taper of the grip faces (rad, + narrowing upwards), the object's centre (m, world).
    """

    visual_id: str
    material: str
    size_m: tuple[float, float, float]
    surface_angle_rad: float
    position_m: tuple[float, float, float]

    def __post_init__(self) -> None:
        size = tuple(finite_number(s, "percept: size_m") for s in self.size_m)
        if len(size) != 3 or min(size) <= 0.0:
            raise UserError(f"percept: size_m must be 3 positive numbers, got {self.size_m}")
        pos = tuple(finite_number(s, "percept: position_m") for s in self.position_m)
        if len(pos) != 3:
            raise UserError(f"percept: position_m must be 3 numbers, got {self.position_m}")
        object.__setattr__(self, "size_m", size)
        object.__setattr__(self, "position_m", pos)
        object.__setattr__(self, "surface_angle_rad",
                           finite_number(self.surface_angle_rad, "percept: surface_angle_rad"))


def repair_dead_taxels(block: TaxelBlock) -> TaxelBlock:
    """``block`` with its dead taxels filled in from their live neighbours.

    A real tactile array has dead elements (broken traces, saturated or unplugged
    cells), and its readers mask them out (a calibration map); here they are found
    from the data: a taxel whose normal and both shear channels read exactly 0.0 in
    every sample of the block is dead, because a live element's reading always carries
    the sensor's noise (the simulator's 0.2 mN, never clipped: ``sim/kernels.py``).
    Each dead taxel gets, per sample and channel, the mean of its live 8-neighbours
    (0 where it has none). Only trusted on a noisy pad: when half the pad or more reads
    exactly zero the block is a noise-free simulation's (out of contact is exactly 0
    there), and it is returned unchanged, as is any block without a dead taxel, so a
    healthy sensor's data are untouched bit for bit (the estimators' datasets, the
    committed models' test sets).
    """
    n, sx, sy = block.normal_n, block.shear_x_n, block.shear_y_n
    dead = ~(n.any(axis=0) | sx.any(axis=0) | sy.any(axis=0))
    k = int(np.count_nonzero(dead))
    if k == 0 or 2 * k >= dead.size:
        return block
    live = (~dead).astype(np.float32)
    rows, cols = dead.shape

    def neighbours(a: np.ndarray) -> np.ndarray:
        p = np.pad(a, [(0, 0)] * (a.ndim - 2) + [(1, 1), (1, 1)])
        out = np.zeros_like(a)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr or dc:
                    out += p[..., 1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
        return out

    count = neighbours(live)
    safe = np.where(count > 0, count, 1.0)
    filled = {}
    for name, a in (("normal_n", n), ("shear_x_n", sx), ("shear_y_n", sy)):
        a = np.asarray(a, dtype=np.float32)
        est = neighbours(a * live) / safe
        filled[name] = np.where(dead & (count > 0), est, a).astype(np.float32)
    return replace(block, **filled)
