"""Material catalogue: friction of fingertip skin against a material, density."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

from dexgrip_ros.errors import SpecError

MU_MAX = 3.0


@dataclass(frozen=True)
class Material:
    """Skin-on-material friction and bulk density of one material."""

    name: str
    mu_static: float
    mu_dynamic: float
    density_kg_m3: float
    source: str = ""

    def validate(self) -> Material:
        for field in ("mu_static", "mu_dynamic"):
            mu = getattr(self, field)
            if not isinstance(mu, (int, float)) or not math.isfinite(mu) or not 0.0 < mu <= MU_MAX:
                raise SpecError(f"material '{self.name}': {field} must be in (0, {MU_MAX:g}], "
                                f"got {mu!r}")
        if self.mu_dynamic > self.mu_static:
            raise SpecError(f"material '{self.name}': mu_dynamic ({self.mu_dynamic:g}) must not "
                            f"exceed mu_static ({self.mu_static:g})")
        d = self.density_kg_m3
        if not isinstance(d, (int, float)) or not math.isfinite(d) or d <= 0.0:
            raise SpecError(f"material '{self.name}': density_kg_m3 must be positive, got {d!r}")
        return self

    @classmethod
    def uniform(cls, mu: float, name: str | None = None, density_kg_m3: float = 1000.0,
                mu_dynamic: float | None = None) -> Material:
        """A test/experiment material with the given friction (mu_dynamic defaults to mu)."""
        m = cls(name or f"mu={mu:g}", float(mu), float(mu if mu_dynamic is None else mu_dynamic),
                float(density_kg_m3), "synthetic")
        return m.validate()


def default_materials_path() -> Path:
    """``config/materials.yaml`` in the source tree, else the ament share dir."""
    candidates = [
        Path(__file__).resolve().parents[2] / "config" / "materials.yaml",
        Path(sys.prefix) / "share" / "dexgrip_ros" / "config" / "materials.yaml",
    ]
    for path in candidates:
        if path.is_file():
            return path
    raise SpecError("materials catalogue not found (looked in: "
                    + ", ".join(str(c) for c in candidates) + ")")


def load_materials(path: str | Path | None = None) -> dict[str, Material]:
    """Load and validate the material catalogue (default ``config/materials.yaml``)."""
    import yaml

    path = Path(path) if path is not None else default_materials_path()
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise SpecError(f"cannot read materials file '{path}': {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise SpecError(f"materials file '{path}' is not valid YAML: {exc}") from None
    table = (doc or {}).get("materials") if isinstance(doc, dict) else None
    if not isinstance(table, dict) or not table:
        raise SpecError(f"materials file '{path}': expected a non-empty 'materials:' mapping")
    out: dict[str, Material] = {}
    for name, entry in table.items():
        if not isinstance(entry, dict):
            raise SpecError(f"materials file '{path}': entry '{name}' must be a mapping")
        try:
            mat = Material(str(name), float(entry["mu_static"]),
                           float(entry.get("mu_dynamic", entry["mu_static"])),
                           float(entry["density_kg_m3"]), str(entry.get("source", "")).strip())
        except KeyError as exc:
            raise SpecError(f"materials file '{path}': '{name}' lacks {exc.args[0]}") from None
        except (TypeError, ValueError):
            raise SpecError(f"materials file '{path}': '{name}' has a non-numeric value") from None
        out[str(name)] = mat.validate()
    return out
