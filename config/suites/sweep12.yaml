# A 12-object subset of the standard suite for the controller's sensitivity sweep
# (docs/ROBUSTNESS.md): the objects where the constants decide -- slippery and heavy,
# tapered, off-centre, look-alike cups, materials vision does not name -- so a sweep of
# 11 conditions costs about a quarter of the standard suite's. Keys: control/suite.py.
name: sweep12
objects:
- {name: silk_200g, material: silk, mass_kg: 0.2}
- {name: wet_glass_200g, material: wet_glass, mass_kg: 0.2}
- {name: wood_1000g, material: wood, mass_kg: 1.0}
- {name: silk_1000g, material: silk, mass_kg: 1.0}
- {name: slick_0.2_1000g, material: plastic, mu: 0.2, mass_kg: 1.0, visual_id: plastic_block}
- {name: grippy_1.2_1000g, material: plastic, mu: 1.2, mass_kg: 1.0, visual_id: plastic_block}
- {name: cup_mu0.25, material: glass, mu: 0.25, mass_kg: 0.3, visual_id: glass_cup}
- {name: unknown_wet_glass_300g, material: wet_glass, mass_kg: 0.3, unknown: true}
- {name: taper_+20deg, material: wood, mass_kg: 0.3, taper_deg: 20}
- {name: taper_+15deg_silk, material: silk, mass_kg: 0.2, taper_deg: 15}
- name: com_x-20mm
  material: plastic
  mass_kg: 0.4
  com_offset_m: [-0.02, 0.0, 0.0]
- {name: glass_wetglass_faces, material: glass, material_finger: wet_glass, mass_kg: 0.3}
