"""Materials, object specs, skin config and commands: validation with clear messages."""

import math

import pytest

from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.materials import Material, load_materials
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.errors import SpecError, UserError
from dexgrip_ros.sim.skin import SkinConfig


@pytest.fixture(scope="module")
def materials():
    return load_materials()


def test_catalogue_has_sourced_materials(materials):
    for name in ("sandpaper", "suede", "wood", "plastic", "silk", "wet_glass"):
        m = materials[name]
        assert 0.0 < m.mu_dynamic <= m.mu_static <= 3.0
        assert m.density_kg_m3 > 0
        assert m.source, f"{name} has no source"


def test_from_dict_builds_spec(materials):
    spec = ObjectSpec.from_dict({"material": "wood", "size_m": [0.05, 0.04, 0.08],
                                 "mass_kg": 0.3, "surface_angle_deg": 10.0}, materials)
    assert spec.mass == pytest.approx(0.3)
    assert spec.face_materials["finger"].name == "wood"
    by_density = ObjectSpec.from_dict({"material": "wood", "size_m": [0.05, 0.04, 0.08],
                                       "mass_kg": None}, materials)
    assert by_density.mass == pytest.approx(600.0 * 0.05 * 0.04 * 0.08)


@pytest.mark.parametrize("d, match", [
    ({"material": "wood", "mass_kg": -0.1}, "mass_kg"),
    ({"material": "wood", "mass_kg": 0.004}, "minimum"),
    ({"material": "unobtainium"}, "unknown material 'unobtainium'"),
    ({"material": "wood", "size_m": [0.05, float("nan"), 0.08]}, "finite"),
    ({"material": "wood", "surface_angle_deg": 45.0}, "surface_angle_deg"),
    ({"material": "wood", "com_offset_m": [0.0, 0.0, 0.5]}, "outside the object"),
    ({"material": "wood", "colour": "red"}, "unknown key"),
    ({"size_m": [0.05, 0.04, 0.08]}, "'material' is required"),
])
def test_bad_specs_rejected(materials, d, match):
    with pytest.raises(SpecError, match=match):
        ObjectSpec.from_dict(d, materials)


@pytest.mark.parametrize("mu", [0.0, -0.5, 3.5, float("nan")])
def test_mu_outside_range_rejected(mu):
    with pytest.raises(SpecError, match=r"mu_static must be in \(0, 3\]"):
        Material("bad", mu, 0.1 if math.isfinite(mu) and mu > 0.1 else mu, 1000.0).validate()
    with pytest.raises(SpecError, match="mu"):
        ObjectSpec(material=Material("bad", mu, mu, 1000.0)).validate()


def test_bad_materials_file(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text("materials:\n  ice:\n    mu_static: 4.0\n    density_kg_m3: 900\n")
    with pytest.raises(SpecError, match="ice"):
        load_materials(f)
    with pytest.raises(SpecError, match="cannot read"):
        load_materials(tmp_path / "missing.yaml")


def test_grid_too_large_for_pad():
    SkinConfig(rows=29, cols=29).validate()
    with pytest.raises(SpecError, match="beyond the pad"):
        SkinConfig(rows=29, cols=29, pitch_m=1.5e-3).validate()
    with pytest.raises(SpecError, match="rows"):
        SkinConfig(rows=0).validate()


@pytest.mark.parametrize("kw, match", [
    ({"grip_force_n": float("nan")}, "grip_force_n must be finite"),
    ({"load_force_thumb_n": float("inf")}, "load_force_thumb_n"),
    ({"arm_velocity_mps": (0.0, float("nan"), 0.0)}, "arm_velocity_mps"),
    ({"grip_force_n": -1.0}, ">= 0"),
    ({"grip_force_n": 500.0}, "exceeds"),
])
def test_bad_commands_rejected(kw, match):
    with pytest.raises(UserError, match=match):
        GripCommand(**kw).validate()


@pytest.mark.parametrize("visual_id", ["a\nb", "\x1b[31mred", " cup", "cup ", "x" * 129])
def test_visual_ids_are_labels_a_person_can_read(visual_id):
    """issue 12: control characters in visual_id were accepted (and logged raw)."""
    with pytest.raises(SpecError, match="visual_id"):
        ObjectSpec.from_dict({"material": "wood", "visual_id": visual_id}, load_materials())
