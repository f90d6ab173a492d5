"""Fault injection (no ROS): the partial failures of issue 12 item 4, one implementation.

A :class:`FaultSpec` names one *condition* of the hand: what is broken and how badly.
It is applied where the fault physically is, identically in the node graph and in
the in-process loop (:func:`dexgrip_ros.control.closedloop.run_lift`):

=====================  =====================================  ===========================
condition (YAML key)   what it does                           where (graph / in process)
=====================  =====================================  ===========================
``dead_taxels``        a share of each pad's taxels, chosen   sim_node ``fault.dead_taxels``,
                       with ``dead_taxel_seed``, reads 0       ``fault.dead_taxel_seed`` /
                       force (normal and shear, no noise)      :meth:`TaxelFaults.apply`
``silence``            afferent classes (``FA_I``, ...) that   afferent_node ``fault.silence``
                       fire no spike (the units exist)         / :class:`SpikeChannel`
``afferent_noise_      the noise the afferent units encode is  afferent_node
scale``                this many times the taxel sensor's:     ``fault.noise_scale``
                       seeded white noise of sd                / :class:`SpikeChannel`
                       sigma * sqrt(scale^2 - 1) is added to
                       each force sample before encoding
``spike_latency_       the spike stream arrives this many      afferent_node
ticks``                ticks late: at tick k the controller    ``fault.spike_latency_ticks``
                       and the estimator get the spikes of     / :class:`SpikeChannel`
                       tick k - n (restamped to tick k; no
                       spike in the first n ticks)
``percept_material``   vision names this material instead of   sim_node
                       the true one (``unknown``: it names     ``fault.percept_material`` /
                       none); an object vision cannot name     :meth:`FaultSpec.percept`
                       stays unknown
``stale_memory``       memory starts with a record of every    a pre-seeded memory database /
                       catalogue material whose force ratio    :meth:`FaultSpec.seed_memory`
                       and density are the catalogue's x
                       ``force_ratio_scale`` / ``density_scale``
``phase``              controller constants overridden         controller_node ``phase.<field>``
                       (``{k_ann: 0.25}``), for sensitivity    / ``PhaseParams``
=====================  =====================================  ===========================

A faults file (YAML, parsed as data)::

    conditions:
      - {name: baseline}
      - {name: dead_10pct, dead_taxels: 0.1}
      - {name: stale_memory, stale_memory: {force_ratio_scale: 0.5, density_scale: 0.5}}
    sweep:                        # optional: one condition per constant and factor
      constants: [k_ann, k_mec]   # PhaseParams fields
      factors: [0.5, 1.5]

Every problem is one line (:class:`~dexgrip_ros.errors.UserError`).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.errors import UserError

#: afferent class names (dexgrip_ros.afferents.params.CLASS_CODES, without importing numba)
CLASSES = {"FA_I": 0, "SA_I": 1, "FA_II": 2, "SA_II": 3}
FAULT_KEYS = ("name", "dead_taxels", "dead_taxel_seed", "silence", "afferent_noise_scale",
              "spike_latency_ticks", "percept_material", "stale_memory", "phase")
STALE_KEYS = ("force_ratio_scale", "density_scale", "lift_count")
MAX_LATENCY_TICKS = 50
MAX_NOISE_SCALE = 100.0


def _number(value: Any, what: str, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not lo <= value <= hi:
        raise UserError(f"{what} must be a number in [{lo:g}, {hi:g}], got {value!r}"[:200])
    return float(value)


def _integer(value: Any, what: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or int(value) != value or not lo <= value <= hi:
        raise UserError(f"{what} must be an integer in [{lo}, {hi}], got {value!r}"[:200])
    return int(value)


def phase_fields() -> dict[str, type]:
    """The phase controller's numeric constants and their types (int or float), generically."""
    from dexgrip_ros.control.phase import PhaseParams

    out = {}
    default = PhaseParams()
    for f in fields(PhaseParams):
        v = getattr(default, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            continue
        out[f.name] = int if isinstance(v, int) else float
    return out


def phase_value(name: str, value: Any, what: str = "phase") -> int | float:
    """``value`` as the type of PhaseParams field ``name``; UserError if unknown or invalid."""
    from dexgrip_ros.control.phase import PhaseParams

    kinds = phase_fields()
    if name not in kinds:
        raise UserError(f"{what}: unknown controller constant '{name}'"[:200]
                        + " (PhaseParams fields, docs/CONTROL.md)")
    if kinds[name] is int:
        v: int | float = _integer(value, f"{what}.{name}", 0, 10**6)
    else:
        v = _number(value, f"{what}.{name}", 0.0, 1e6)
    replace(PhaseParams(), **{name: v}).validate()
    return v


@dataclass(frozen=True)
class StaleMemory:
    """A wrong remembered record per material: the catalogue's values scaled."""

    force_ratio_scale: float = 1.0
    density_scale: float = 1.0
    lift_count: int = 5


@dataclass(frozen=True)
class FaultSpec:
    """One condition (module docstring); the default is the intact hand."""

    name: str = "baseline"
    dead_taxels: float = 0.0
    dead_taxel_seed: int = 0
    silence: tuple[str, ...] = ()
    afferent_noise_scale: float = 1.0
    spike_latency_ticks: int = 0
    percept_material: str = ""
    stale_memory: StaleMemory | None = None
    phase: tuple[tuple[str, int | float], ...] = field(default=())

    # -- building -----------------------------------------------------------------
    @classmethod
    def from_dict(cls, d: Any, materials: Mapping[str, Any] | None = None) -> FaultSpec:
        """A validated condition from plain data (one YAML entry)."""
        if not isinstance(d, Mapping):
            raise UserError(f"fault condition must be a mapping, got {type(d).__name__}")
        name = d.get("name", "condition")
        if not isinstance(name, str) or not name or len(name) > 80 or not name.isprintable():
            raise UserError(f"fault condition: name must be a printable string of 1-80 "
                            f"characters, got {name!r}"[:200])
        what = f"fault condition {name}"
        bad = sorted(str(k)[:40] for k in set(d) - set(FAULT_KEYS))
        if bad:
            raise UserError(f"{what}: unknown key(s) {', '.join(bad)} "
                            f"(allowed: {', '.join(FAULT_KEYS)})")
        kw: dict[str, Any] = {"name": name}
        if "dead_taxels" in d:
            kw["dead_taxels"] = _number(d["dead_taxels"], f"{what}: dead_taxels", 0.0, 1.0)
        if "dead_taxel_seed" in d:
            kw["dead_taxel_seed"] = _integer(d["dead_taxel_seed"], f"{what}: dead_taxel_seed",
                                             0, 2**31 - 1)
        if "silence" in d:
            s = d["silence"]
            s = [s] if isinstance(s, str) else s
            if not isinstance(s, list) or any(not isinstance(c, str) or c not in CLASSES
                                              for c in s):
                raise UserError(f"{what}: silence must be a list of {', '.join(CLASSES)}, "
                                f"got {d['silence']!r}"[:200])
            kw["silence"] = tuple(c for c in CLASSES if c in s)
        if "afferent_noise_scale" in d:
            kw["afferent_noise_scale"] = _number(d["afferent_noise_scale"],
                                                 f"{what}: afferent_noise_scale", 1.0,
                                                 MAX_NOISE_SCALE)
        if "spike_latency_ticks" in d:
            kw["spike_latency_ticks"] = _integer(d["spike_latency_ticks"],
                                                 f"{what}: spike_latency_ticks", 0,
                                                 MAX_LATENCY_TICKS)
        if "percept_material" in d:
            m = d["percept_material"]
            if m is None:
                m = ""
            if not isinstance(m, str):
                raise UserError(f"{what}: percept_material must be a material name or "
                                f"'unknown', got {m!r}"[:200])
            kw["percept_material"] = m
        if d.get("stale_memory") is not None:
            sm = d["stale_memory"]
            if not isinstance(sm, Mapping):
                raise UserError(f"{what}: stale_memory must be a mapping ({', '.join(STALE_KEYS)})")
            bad = sorted(str(k)[:40] for k in set(sm) - set(STALE_KEYS))
            if bad:
                raise UserError(f"{what}: stale_memory: unknown key(s) {', '.join(bad)} "
                                f"(allowed: {', '.join(STALE_KEYS)})")
            kw["stale_memory"] = StaleMemory(
                _number(sm.get("force_ratio_scale", 1.0), f"{what}: stale_memory.force_ratio_scale",
                        0.01, 100.0),
                _number(sm.get("density_scale", 1.0), f"{what}: stale_memory.density_scale",
                        0.01, 100.0),
                _integer(sm.get("lift_count", 5), f"{what}: stale_memory.lift_count", 1, 1000))
        if d.get("phase") is not None:
            ph = d["phase"]
            if not isinstance(ph, Mapping):
                raise UserError(f"{what}: phase must be a mapping of controller constants")
            kw["phase"] = tuple((str(k), phase_value(str(k), v, f"{what}: phase"))
                                for k, v in ph.items())
        return cls(**kw).validate(materials)

    def validate(self, materials: Mapping[str, Any] | None = None) -> FaultSpec:
        """Checks what needs the catalogue (the percept's material); returns self."""
        m = self.percept_material
        if m and m != "unknown":
            if materials is None:
                from dexgrip_ros.core.materials import load_materials

                materials = load_materials()
            if m not in materials:
                raise UserError(f"fault condition {self.name}: percept_material: unknown "
                                f"material {m!r}"[:200]
                                + f" (known: {', '.join(sorted(materials))}, or 'unknown')")
        return self

    # -- what it changes ------------------------------------------------------------
    @property
    def active(self) -> bool:
        return self != FaultSpec(name=self.name)

    def describe(self) -> str:
        """A short text of what is broken ('intact' for none)."""
        parts = []
        if self.dead_taxels:
            parts.append(f"{self.dead_taxels:.0%} dead taxels")
        if self.silence:
            parts.append("/".join(self.silence) + " silenced")
        if self.afferent_noise_scale != 1.0:
            parts.append(f"afferent noise x{self.afferent_noise_scale:g}")
        if self.spike_latency_ticks:
            parts.append(f"spikes {self.spike_latency_ticks} ticks late")
        if self.percept_material:
            parts.append(f"vision says {self.percept_material}")
        if self.stale_memory:
            s = self.stale_memory
            parts.append(f"stale memory (ratio x{s.force_ratio_scale:g}, density "
                         f"x{s.density_scale:g})")
        for k, v in self.phase:
            parts.append(f"{k}={v:g}")
        return ", ".join(parts) or "intact"

    def phase_params(self):
        """PhaseParams with this condition's overrides."""
        from dexgrip_ros.control.phase import PhaseParams

        return replace(PhaseParams(), **dict(self.phase)).validate()

    def percept(self, percept):
        """What vision reports under this fault (an ObjectPercept)."""
        if not self.percept_material or percept.material == "unknown":
            return percept
        if hasattr(percept, "__dataclass_fields__"):
            return replace(percept, material=self.percept_material)
        return type(percept)(**{**vars(percept), "material": self.percept_material})

    def seed_memory(self, store, materials: Mapping[str, Any] | None = None) -> int:
        """Write the stale records into a MemoryStore; how many materials were seeded."""
        if self.stale_memory is None:
            return 0
        from dexgrip_ros.memory import MaterialRecord

        if materials is None:
            from dexgrip_ros.core.materials import load_materials

            materials = load_materials()
        s = self.stale_memory
        for m in materials.values():
            ratio = s.force_ratio_scale / float(m.mu_static)
            rec = MaterialRecord(material=m.name, density_kg_m3=float(m.density_kg_m3) *
                                 s.density_scale, force_ratio=ratio, friction=1.0 / ratio)
            for _ in range(s.lift_count):       # the same observation: lift_count = n
                store.update(rec)
        return len(materials)

    def node_params(self, sensor_noise_n: float) -> dict[str, dict[str, Any]]:
        """The graph's node parameters of this condition (sim, afferent and controller nodes)."""
        return {
            "sim_node": {"fault.dead_taxels": float(self.dead_taxels),
                         "fault.dead_taxel_seed": int(self.dead_taxel_seed),
                         "fault.percept_material": self.percept_material},
            "afferent_node": {"fault.silence": ",".join(self.silence),
                              "fault.noise_scale": float(self.afferent_noise_scale),
                              "fault.sensor_noise_n": float(sensor_noise_n),
                              "fault.spike_latency_ticks": int(self.spike_latency_ticks)},
            "controller_node": {f"phase.{k}": v for k, v in self.phase},
        }


def parse_silence(text: str) -> tuple[str, ...]:
    """``"FA_I,SA_II"`` (a node parameter) as class names; UserError if unknown."""
    names = [t.strip() for t in str(text).split(",") if t.strip()]
    bad = [n for n in names if n not in CLASSES]
    if bad:
        raise UserError(f"unknown afferent class(es) {', '.join(bad)[:80]} "
                        f"(known: {', '.join(CLASSES)})")
    return tuple(c for c in CLASSES if c in names)


def sweep_conditions(constants: Sequence[str], factors: Sequence[float]) -> list[FaultSpec]:
    """One condition per constant and factor: the constant at default x factor."""
    from dexgrip_ros.control.phase import PhaseParams

    default = PhaseParams()
    kinds = phase_fields()
    out = []
    for c in constants:
        if not isinstance(c, str) or c not in kinds:
            raise UserError(f"sweep: unknown controller constant '{str(c)[:60]}' "
                            "(PhaseParams fields)")
        for f in factors:
            f = _number(f, "sweep: factor", 0.0, 100.0)
            v = getattr(default, c) * f
            if kinds[c] is int:
                v = max(1, int(round(v))) if getattr(default, c) >= 1 else int(round(v))
            if c in ("k_ann", "k_mec"):          # their valid range ends at 1
                v = min(v, 1.0)
            out.append(FaultSpec(name=f"{c} x{f:g}", phase=((c, phase_value(c, v, "sweep")),)))
    return out


def load_faults(path: str | Path) -> list[FaultSpec]:
    """The conditions of a faults file (module docstring); UserError (one line) on a problem."""
    from dexgrip_ros.paths import read_yaml

    p = Path(path)
    data = read_yaml(p, "faults")
    if not isinstance(data, Mapping) or not (data.get("conditions") or data.get("sweep")):
        raise UserError(f"faults {p}: needs a 'conditions' list or a 'sweep' mapping")
    bad = sorted(str(k)[:40] for k in set(data) - {"conditions", "sweep"})
    if bad:
        raise UserError(f"faults {p}: unknown key(s) {', '.join(bad)} (allowed: conditions, sweep)")
    from dexgrip_ros.core.materials import load_materials

    materials = load_materials()
    out: list[FaultSpec] = []
    conds = data.get("conditions") or []
    if not isinstance(conds, list):
        raise UserError(f"faults {p}: 'conditions' must be a list")
    try:
        for i, entry in enumerate(conds):
            merged = {"name": f"condition_{i}", **entry} if isinstance(entry, Mapping) else entry
            out.append(FaultSpec.from_dict(merged, materials))
        sw = data.get("sweep")
        if sw is not None:
            if not isinstance(sw, Mapping) or not isinstance(sw.get("constants"), list) \
                    or not isinstance(sw.get("factors", [0.5, 1.5]), list):
                raise UserError("sweep: needs 'constants' (a list of PhaseParams fields) and "
                                "optionally 'factors' (a list, default [0.5, 1.5])")
            out += sweep_conditions(sw["constants"], sw.get("factors", [0.5, 1.5]))
    except UserError as exc:
        raise UserError(f"faults {p}: {exc}") from None
    names = [c.name for c in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise UserError(f"faults {p}: condition names must be unique, repeated: {', '.join(dup)}")
    return out


# -- the sensor: dead taxels --------------------------------------------------------
def dead_mask(rows: int, cols: int, fraction: float, seed: int, digit_index: int) -> np.ndarray:
    """Which taxels of a pad are dead (bool, rows x cols): round(fraction x n), seeded."""
    n = rows * cols
    k = int(round(float(fraction) * n))
    mask = np.zeros(n, bool)
    if k:
        rng = np.random.default_rng([int(seed), int(digit_index), 0x7A7E1])
        mask[rng.choice(n, size=k, replace=False)] = True
    return mask.reshape(rows, cols)


class TaxelFaults:
    """Dead taxels of both pads: a dead taxel reads 0 force (normal and shear, no noise)."""

    def __init__(self, fraction: float = 0.0, seed: int = 0) -> None:
        self.fraction = _number(fraction, "dead taxel fraction", 0.0, 1.0)
        self.seed = int(seed)
        self._masks: dict[tuple[str, int, int], np.ndarray] = {}

    def mask(self, digit: str, rows: int, cols: int) -> np.ndarray:
        key = (digit, rows, cols)
        if key not in self._masks:
            self._masks[key] = dead_mask(rows, cols, self.fraction, self.seed,
                                         DIGITS.index(digit) if digit in DIGITS else 0)
        return self._masks[key]

    def apply(self, block):
        """The TaxelBlock as the broken sensor reports it (the same block when none is dead)."""
        if self.fraction <= 0.0:
            return block
        m = self.mask(block.digit, block.rows, block.cols)
        if not m.any():
            return block
        out = {}
        for name in ("normal_n", "shear_x_n", "shear_y_n"):
            a = np.array(getattr(block, name), dtype=np.float32, copy=True)
            a[:, m] = 0.0
            out[name] = a
        return replace(block, **out)

    def apply_all(self, blocks: Mapping[str, Any]) -> dict[str, Any]:
        return {d: self.apply(b) for d, b in blocks.items()}


# -- the afferents: silenced classes, noise, latency ----------------------------------
class SpikeChannel:
    """One digit's taxels -> spikes path with its faults (afferent_node and the loop).

    ``encode(pop, block)`` adds the extra noise to the forces, runs the population,
    drops the silenced classes' spikes and delays the stream. Stateful (the noise
    generator, the delay line): one per digit and scene; :meth:`reset` at a new scene.
    """

    def __init__(self, silence: Sequence[str] = (), noise_scale: float = 1.0,
                 sensor_noise_n: float = 0.0, latency_ticks: int = 0, seed: int = 0,
                 digit_index: int = 0) -> None:
        self.silence = tuple(silence)
        self.codes = np.array([CLASSES[c] for c in self.silence], np.int64)
        scale = _number(noise_scale, "afferent noise scale", 1.0, MAX_NOISE_SCALE)
        base = _number(sensor_noise_n, "sensor noise", 0.0, 1.0)
        self.extra_sd = base * math.sqrt(scale * scale - 1.0)
        self.latency = _integer(latency_ticks, "spike latency (ticks)", 0, MAX_LATENCY_TICKS)
        self.seed, self.digit_index = int(seed), int(digit_index)
        self.reset()

    @property
    def active(self) -> bool:
        return bool(self.silence) or self.extra_sd > 0 or self.latency > 0

    def reset(self) -> None:
        self._rng = np.random.default_rng([self.seed, self.digit_index, 0xAFFE])
        self._line: deque = deque()

    def encode(self, pop, normal, shear_x, shear_y, t0: float | None = None):
        """The SpikeBlock the consumers get for this block of forces."""
        if self.extra_sd > 0:
            shape = np.shape(normal)
            noise = self._rng.normal(0.0, self.extra_sd, (3,) + tuple(shape)).astype(np.float32)
            # a normal force below the population's negative tolerance would reject the
            # block (the sensor's own noise stays above it): the noisy reading is clipped
            floor = -0.99 * float(getattr(pop, "negative_tolerance_n", 0.0))
            normal = np.maximum(np.asarray(normal, np.float32) + noise[0], floor)
            shear_x = np.asarray(shear_x, np.float32) + noise[1]
            shear_y = np.asarray(shear_y, np.float32) + noise[2]
        block = pop.process(normal, shear_x, shear_y, t0=t0)
        if self.codes.size and len(block):
            keep = ~np.isin(pop.unit_class[block.unit_index], self.codes)
            block = replace(block, unit_index=block.unit_index[keep],
                            bin_index=block.bin_index[keep])
        if self.latency == 0:
            return block
        self._line.append(block)
        if len(self._line) <= self.latency:
            e = np.zeros(0, dtype=block.unit_index.dtype)
            return replace(block, unit_index=e, bin_index=e.copy())
        old = self._line.popleft()
        keep = old.bin_index < block.n_bins
        return replace(block, unit_index=old.unit_index[keep], bin_index=old.bin_index[keep])


def spike_channels(spec: FaultSpec, sensor_noise_n: float, seed: int) -> dict[str, SpikeChannel]:
    """A SpikeChannel per digit for ``spec`` (seeded ``seed``, digit index as afferent_node)."""
    return {d: SpikeChannel(spec.silence, spec.afferent_noise_scale, sensor_noise_n,
                            spec.spike_latency_ticks, seed, j) for j, d in enumerate(DIGITS)}
