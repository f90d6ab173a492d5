"""Object specifications: size, mass or density, material, taper, centre of mass."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from dexgrip_ros.core.constants import GRAVITY_MPS2
from dexgrip_ros.core.materials import Material
from dexgrip_ros.errors import SpecError, echo, finite_number, label

ALPHA_MAX_DEG = 30.0
MAX_SIZE_M = 0.3
MAX_GRIP_WIDTH_M = 0.1
MAX_MASS_KG = 5.0
MIN_MASS_KG = 0.01   # lighter objects make the 1 kHz explicit fingertip contact unstable
#: The standard test object: a 50 x 40 x 80 mm box (x, grip width y, height z), about
#: the size of the thesis's "weight 200" object in a two-finger precision grip.
DEFAULT_SIZE_M = (0.05, 0.04, 0.08)
#: Its default mass (kg): the thesis's slip experiment lifts a 200 g object (§5.3).
DEFAULT_MASS_KG = 0.2


def _finite(value: Any, what: str) -> float:
    return finite_number(value, f"object spec: {what}", SpecError)


def _vec3(value: Any, what: str) -> tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise SpecError(f"object spec: {what} must be 3 numbers, got {echo(value)}")
    return tuple(_finite(v, what) for v in value)  # type: ignore[return-value]


@dataclass
class ObjectSpec:
    """A graspable object: a box whose two grip faces may taper by ``surface_angle_deg``.

    Geometry (object frame, origin at the geometric centre): ``size_m = (sx, sy, sz)``;
    the grip axis is y, the thumb touches the -y face and the finger the +y face;
    ``sy`` is the grip width at mid height.  With surface angle alpha > 0 the grip faces
    lean inwards towards the top (outward normal tilted up by alpha, object narrower at
    the top); alpha < 0 widens it towards the top.  ``mass_kg`` wins over
    ``density_kg_m3``; with neither, the material's density is used.
    """

    size_m: tuple[float, float, float] = DEFAULT_SIZE_M
    material: Material = field(default_factory=lambda: Material.uniform(0.6, "plastic",
                                                                        1050.0, 0.5))
    mass_kg: float | None = DEFAULT_MASS_KG
    density_kg_m3: float | None = None
    material_finger: Material | None = None
    surface_angle_deg: float = 0.0
    com_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    visual_id: str = ""
    name: str = "object"

    # ---------------------------------------------------------------- derived
    @property
    def volume_m3(self) -> float:
        sx, sy, sz = self.size_m
        return sx * sy * sz  # trapezoidal cross-section with mean width sy

    @property
    def mass(self) -> float:
        if self.mass_kg is not None:
            return float(self.mass_kg)
        rho = self.density_kg_m3 if self.density_kg_m3 is not None else \
            self.material.density_kg_m3
        return float(rho) * self.volume_m3

    @property
    def weight_n(self) -> float:
        return self.mass * GRAVITY_MPS2

    @property
    def face_materials(self) -> dict[str, Material]:
        return {"thumb": self.material, "finger": self.material_finger or self.material}

    @property
    def alpha_rad(self) -> float:
        return math.radians(self.surface_angle_deg)

    # ------------------------------------------------------------- validation
    def validate(self) -> ObjectSpec:
        size = _vec3(self.size_m, "size_m")
        if any(s <= 0.0 or s > MAX_SIZE_M for s in size):
            raise SpecError(f"object spec: size_m entries must be in (0, {MAX_SIZE_M}] m, "
                            f"got {self.size_m}")
        self.size_m = size
        if size[1] > MAX_GRIP_WIDTH_M:
            raise SpecError(f"object spec: grip width size_m[1]={size[1]:g} m exceeds the hand "
                            f"opening ({MAX_GRIP_WIDTH_M} m)")
        for mat in (self.material, self.material_finger):
            if mat is not None:
                if not isinstance(mat, Material):
                    raise SpecError(f"object spec: material must be a Material, got {mat!r}")
                mat.validate()
        alpha = _finite(self.surface_angle_deg, "surface_angle_deg")
        if abs(alpha) > ALPHA_MAX_DEG:
            raise SpecError(f"object spec: surface_angle_deg must be in [-{ALPHA_MAX_DEG:g}, "
                            f"{ALPHA_MAX_DEG:g}], got {alpha:g}")
        self.surface_angle_deg = alpha
        narrow = size[1] - size[2] * math.tan(abs(math.radians(alpha)))
        if narrow < 0.004:
            raise SpecError(f"object spec: with surface_angle_deg={alpha:g} the object is "
                            f"{narrow * 1e3:.1f} mm wide at its narrow end (need >= 4 mm)")
        if self.mass_kg is not None:
            m = _finite(self.mass_kg, "mass_kg")
            if m <= 0.0 or m > MAX_MASS_KG:
                raise SpecError(f"object spec: mass_kg must be in (0, {MAX_MASS_KG:g}] kg, "
                                f"got {m:g}")
            if m < MIN_MASS_KG:
                raise SpecError(f"object spec: mass_kg={m:g} kg is below the simulator's "
                                f"minimum of {MIN_MASS_KG:g} kg (contact stability at 1 kHz)")
            self.mass_kg = m
        elif self.density_kg_m3 is not None:
            d = _finite(self.density_kg_m3, "density_kg_m3")
            if d <= 0.0:
                raise SpecError(f"object spec: density_kg_m3 must be positive, got {d:g}")
            self.density_kg_m3 = d
        if not MIN_MASS_KG <= self.mass <= MAX_MASS_KG:
            raise SpecError(f"object spec: resulting mass {self.mass:g} kg outside "
                            f"[{MIN_MASS_KG:g}, {MAX_MASS_KG:g}] kg")
        if self.visual_id != "":
            label(self.visual_id, "object spec: visual_id", SpecError)
        label(self.name, "object spec: name", SpecError)
        com = _vec3(self.com_offset_m, "com_offset_m")
        if any(abs(c) > s / 2 for c, s in zip(com, size, strict=True)):
            raise SpecError(f"object spec: com_offset_m {com} lies outside the object")
        self.com_offset_m = com
        return self

    # ------------------------------------------------------------ conversion
    KEYS = ("name", "size_m", "mass_kg", "density_kg_m3", "material", "material_finger",
            "surface_angle_deg", "com_offset_m", "visual_id")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], materials: Mapping[str, Material]) -> ObjectSpec:
        """Build and validate a spec from plain data; materials are looked up by name."""
        if not isinstance(d, Mapping):
            raise SpecError(f"object spec must be a mapping, got {type(d).__name__}")
        unknown = sorted(set(d) - set(cls.KEYS))
        if unknown:
            raise SpecError(f"object spec: unknown key(s) {', '.join(unknown)} "
                            f"(allowed: {', '.join(cls.KEYS)})")

        def mat(key: str) -> Material | None:
            name = d.get(key)
            if name is None:
                return None
            if isinstance(name, Material):
                return name
            if str(name) not in materials:
                raise SpecError(f"object spec: unknown material '{name}' (known: "
                                f"{', '.join(sorted(materials))})")
            return materials[str(name)]

        material = mat("material")
        if material is None:
            raise SpecError("object spec: 'material' is required")
        kwargs: dict[str, Any] = {"material": material, "material_finger": mat("material_finger")}
        if "size_m" in d:
            kwargs["size_m"] = _vec3(d["size_m"], "size_m")
        if "mass_kg" in d or "density_kg_m3" in d:
            kwargs["mass_kg"] = None if d.get("mass_kg") is None else d["mass_kg"]
            kwargs["density_kg_m3"] = d.get("density_kg_m3")
        for key in ("surface_angle_deg", "visual_id", "name"):
            if key in d:
                kwargs[key] = d[key]
        if "com_offset_m" in d:
            kwargs["com_offset_m"] = _vec3(d["com_offset_m"], "com_offset_m")
        return cls(**kwargs).validate()

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "size_m": list(self.size_m), "mass_kg": self.mass,
                "material": self.material.name,
                "material_finger": self.material_finger.name if self.material_finger else None,
                "mu_thumb": self.face_materials["thumb"].mu_static,
                "mu_finger": self.face_materials["finger"].mu_static,
                "surface_angle_deg": self.surface_angle_deg,
                "com_offset_m": list(self.com_offset_m), "visual_id": self.visual_id}
