"""Object suites (no ROS): the objects of ``dexgrip suite`` and their summary per controller.

A suite file (YAML)::

    name: standard
    defaults: {size_m: [0.05, 0.04, 0.08]}     # optional, merged into every object
    objects:
      - {name: silk_200g, material: silk, mass_kg: 0.2}
      - {name: glass_slick, material: glass, mu: 0.3, unknown: true, visual_id: glass_cup}
      - {name: two_faces, material: wood, material_finger: suede, mass_kg: 0.3}

Object keys: ``name`` (unique), ``material`` (catalogue, config/materials.yaml),
``material_finger`` (the finger face's material), ``mu`` / ``mu_finger`` (friction
instead of the material's: look-alikes of another friction; ``mu`` is every face of
``material``'s, ``mu_finger`` the finger face's), ``mass_kg``,
``size_m``, ``taper_deg`` (surface angle), ``com_offset_m``, ``visual_id`` (what
vision reports: equal ids look alike), ``unknown`` (vision does not name the material).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.core.materials import Material, load_materials
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.errors import SpecError, UserError

OBJECT_KEYS = ("name", "material", "material_finger", "mu", "mu_finger", "mass_kg", "size_m",
               "taper_deg", "com_offset_m", "visual_id", "unknown")


@dataclass(frozen=True)
class SuiteObject:
    """One object of a suite: the spec the simulator spawns and whether vision names it."""

    spec: ObjectSpec
    unknown: bool = False

    @property
    def name(self) -> str:
        return self.spec.name


def _with_mu(m: Material, mu: float | None, what: str) -> Material:
    if mu is None:
        return m
    if not (isinstance(mu, (int, float)) and math.isfinite(mu) and 0.0 < mu <= 3.0):
        raise SpecError(f"{what}: mu must be in (0, 3], got {mu!r}")
    return Material(m.name, float(mu), float(mu) * m.mu_dynamic / m.mu_static, m.density_kg_m3,
                    f"{m.source} (mu overridden)")


def object_from_dict(d: Mapping[str, Any], materials: Mapping[str, Material] | None = None
                     ) -> SuiteObject:
    """A suite object from plain data (suite files, ``dexgrip lift``'s options)."""
    materials = materials or load_materials()
    if not isinstance(d, Mapping):
        raise SpecError(f"suite object must be a mapping, got {type(d).__name__}")
    name = str(d.get("name", "object"))
    unknown_keys = sorted(set(d) - set(OBJECT_KEYS))
    if unknown_keys:
        raise SpecError(f"suite object {name}: unknown key(s) {', '.join(unknown_keys)} "
                        f"(allowed: {', '.join(OBJECT_KEYS)})")
    mat_name = d.get("material", "plastic")
    if not isinstance(mat_name, str) or mat_name not in materials:
        raise SpecError(f"suite object {name}: unknown material '{str(mat_name)[:60]}' "
                        f"(known: {', '.join(sorted(materials))})")
    thumb = _with_mu(materials[mat_name], d.get("mu"), f"suite object {name}")
    finger = None
    if d.get("material_finger") is not None or d.get("mu_finger") is not None:
        fname = d.get("material_finger") or mat_name
        if not isinstance(fname, str) or fname not in materials:
            raise SpecError(f"suite object {name}: unknown material_finger '{fname}'"[:200])
        # ``mu`` is the material's: a finger face of that same material has it too
        mu_finger = d.get("mu_finger")
        if mu_finger is None and fname == mat_name:
            mu_finger = d.get("mu")
        finger = _with_mu(materials[fname], mu_finger, f"suite object {name} (finger)")
    spec = {"name": name, "material": thumb, "material_finger": finger,
            "visual_id": str(d.get("visual_id") or f"{mat_name}_block"),
            "surface_angle_deg": d.get("taper_deg", 0.0)}
    for key in ("mass_kg", "size_m", "com_offset_m"):
        if d.get(key) is not None:
            spec[key] = d[key]
    unknown = d.get("unknown", False)
    if not isinstance(unknown, bool):
        raise SpecError(f"suite object {name}: unknown must be true or false, got {unknown!r}")
    return SuiteObject(ObjectSpec.from_dict(spec, materials), unknown)


def load_suite(path: str | Path) -> tuple[str, list[SuiteObject]]:
    """The suite's name and objects; UserError (one line) on any problem."""
    from dexgrip_ros.paths import read_yaml

    p = Path(path)
    data = read_yaml(p, "suite")
    if not isinstance(data, Mapping) or not isinstance(data.get("objects"), list) \
            or not data["objects"]:
        raise UserError(f"suite {p}: needs a non-empty 'objects' list")
    defaults = data.get("defaults") or {}
    if not isinstance(defaults, Mapping):
        raise UserError(f"suite {p}: 'defaults' must be a mapping")
    materials = load_materials()
    out = []
    for i, entry in enumerate(data["objects"]):
        if not isinstance(entry, Mapping):
            raise UserError(f"suite {p}: object {i} is not a mapping")
        merged = {**defaults, "name": f"object_{i}", **entry}
        try:
            out.append(object_from_dict(merged, materials))
        except (SpecError, UserError) as exc:
            raise UserError(f"suite {p}: {exc}") from None
    names = [o.name for o in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise UserError(f"suite {p}: object names must be unique, repeated: {', '.join(dup)}")
    return str(data.get("name", p.stem)), out


def _median(values: Sequence[float | None]) -> float | None:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.median(v)) if v else None


#: The score's keys a suite's row keeps (``dexgrip suite``'s results in process and in
#: the fault study; the graph suite keeps the whole lift JSON).
ROW_KEYS = ("lifted", "dropped", "released", "slip_events", "max_slip_fraction",
            "hold_safety_margin", "peak_grip_force_n", "time_to_liftoff_s",
            "hold_max_tilt_deg", "tilted")


def succeeded(row: Mapping[str, Any]) -> bool:
    """A lift's success: released by the truth and not dropped.

    A hold that carried the object turned past ``scoring.TILT_MAX_DEG`` (``tilted``) is
    counted apart (``lift_summary``'s ``tilted``), not taken out of the successes: the
    figures recorded before the tilt was scored stay comparable.
    """
    return bool(row.get("released")) and not row.get("dropped")


def group_rows(rows: Sequence[Mapping[str, Any]], key: str
               ) -> dict[str, list[Mapping[str, Any]]]:
    """The rows per value of ``key``, in order of first appearance."""
    out: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        out.setdefault(r[key], []).append(r)
    return out


def lift_summary(rs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Success, drops, not lifted, median margin and peak grip, slip events of lifts."""
    return {
        "lifts": len(rs),
        "success": sum(succeeded(r) for r in rs),
        "drops": sum(bool(r.get("dropped")) for r in rs),
        "not_lifted": sum(not r.get("lifted") for r in rs),
        "tilted": sum(bool(r.get("tilted")) for r in rs),
        "median_hold_safety_margin": _median([r.get("hold_safety_margin") for r in rs]),
        "median_peak_grip_force_n": _median([r.get("peak_grip_force_n") for r in rs]),
        "slip_events": sum(int(r.get("slip_events") or 0) for r in rs),
    }


def summarise(results: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per controller: success, drops, median safety margin, peak grip, slips, lift-off."""
    return {ctl: {**lift_summary(rs),
                  "median_time_to_liftoff_s": _median([r.get("time_to_liftoff_s") for r in rs])}
            for ctl, rs in group_rows(results, "controller").items()}


def summary_table(summary: Mapping[str, Mapping[str, Any]]) -> str:
    """The summary as a plain-text table."""
    def f(x, fmt):
        return "-" if x is None else format(x, fmt)

    lines = [f"{'controller':<11} {'success':>9} {'drops':>5} {'tilted':>6} {'margin':>7} "
             f"{'peak GF':>8} {'slips':>5} {'liftoff':>8}"]
    for name, s in summary.items():
        lines.append(f"{name:<11} {s['success']:>4}/{s['lifts']:<4} {s['drops']:>5} "
                     f"{s.get('tilted', 0):>6} "
                     f"{f(s['median_hold_safety_margin'], '.2f'):>7} "
                     f"{f(s['median_peak_grip_force_n'], '.1f'):>6} N "
                     f"{s['slip_events']:>5} {f(s['median_time_to_liftoff_s'], '.2f'):>6} s")
    return "\n".join(lines)
