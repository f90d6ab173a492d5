# The standard object suite of `dexgrip suite` (issue 10): every object is lifted by our
# controller and the three baselines (fixed_high, fixed_low, oracle). It spans
# mu 0.2-1.2 (catalogue materials and overridden look-alikes), mass 0.05-1.0 kg,
# taper -20..+20 deg, centre-of-mass offsets, materials vision names and ones it does
# not (unknown: true), visually identical objects of different mu (glass_cup) and
# thumb/finger faces of different materials. Keys: dexgrip_ros/control/suite.py.
# Every object is the standard 50 x 40 x 80 mm box unless size_m says otherwise.
name: standard
objects:
- {name: silk_200g, material: silk, mass_kg: 0.2}
- {name: wood_200g, material: wood, mass_kg: 0.2}
- {name: plastic_200g, material: plastic, mass_kg: 0.2}
- {name: suede_200g, material: suede, mass_kg: 0.2}
- {name: glass_200g, material: glass, mass_kg: 0.2}
- {name: sandpaper_200g, material: sandpaper, mass_kg: 0.2}
- {name: aluminium_200g, material: aluminium, mass_kg: 0.2}
- {name: wet_glass_200g, material: wet_glass, mass_kg: 0.2}
- {name: wood_50g, material: wood, mass_kg: 0.05}
- {name: wood_100g, material: wood, mass_kg: 0.1}
- {name: wood_500g, material: wood, mass_kg: 0.5}
- {name: wood_750g, material: wood, mass_kg: 0.75}
- {name: wood_1000g, material: wood, mass_kg: 1.0}
- {name: silk_50g, material: silk, mass_kg: 0.05}
- {name: silk_500g, material: silk, mass_kg: 0.5}
- {name: silk_1000g, material: silk, mass_kg: 1.0}
- {name: slick_0.2_500g, material: plastic, mu: 0.2, mass_kg: 0.5, visual_id: plastic_block}
- {name: slick_0.2_1000g, material: plastic, mu: 0.2, mass_kg: 1.0, visual_id: plastic_block}
- {name: grippy_1.2_1000g, material: plastic, mu: 1.2, mass_kg: 1.0, visual_id: plastic_block}
- {name: sandpaper_1000g, material: sandpaper, mass_kg: 1.0}
- {name: cup_mu0.25, material: glass, mu: 0.25, mass_kg: 0.3, visual_id: glass_cup}
- {name: cup_mu0.45, material: glass, mu: 0.45, mass_kg: 0.3, visual_id: glass_cup}
- {name: cup_mu0.7, material: glass, mu: 0.7, mass_kg: 0.3, visual_id: glass_cup}
- {name: cup_mu1.0, material: glass, mu: 1.0, mass_kg: 0.3, visual_id: glass_cup}
- {name: unknown_silk_300g, material: silk, mass_kg: 0.3, unknown: true}
- {name: unknown_suede_300g, material: suede, mass_kg: 0.3, unknown: true}
- {name: unknown_wood_600g, material: wood, mass_kg: 0.6, unknown: true}
- {name: unknown_glass_200g, material: glass, mass_kg: 0.2, unknown: true}
- {name: unknown_wet_glass_300g, material: wet_glass, mass_kg: 0.3, unknown: true}
- {name: unknown_sandpaper_800g, material: sandpaper, mass_kg: 0.8, unknown: true}
- {name: taper_-20deg, material: wood, mass_kg: 0.3, taper_deg: -20}
- {name: taper_-10deg, material: wood, mass_kg: 0.3, taper_deg: -10}
- {name: taper_+10deg, material: wood, mass_kg: 0.3, taper_deg: 10}
- {name: taper_+20deg, material: wood, mass_kg: 0.3, taper_deg: 20}
- {name: taper_+15deg_silk, material: silk, mass_kg: 0.2, taper_deg: 15}
- name: com_x+15mm
  material: wood
  mass_kg: 0.4
  com_offset_m: [0.015, 0.0, 0.0]
- name: com_x-20mm
  material: plastic
  mass_kg: 0.4
  com_offset_m: [-0.02, 0.0, 0.0]
- name: com_z+25mm
  material: wood
  mass_kg: 0.4
  com_offset_m: [0.0, 0.0, 0.025]
- name: com_x+15mm_silk
  material: silk
  mass_kg: 0.3
  com_offset_m: [0.015, 0.0, 0.0]
- {name: wood_suede_faces, material: wood, material_finger: suede, mass_kg: 0.3}
- {name: silk_sandpaper_faces, material: silk, material_finger: sandpaper, mass_kg: 0.3}
- {name: glass_wetglass_faces, material: glass, material_finger: wet_glass, mass_kg: 0.3}
- {name: plastic_mu0.3_faces, material: plastic, mu_finger: 0.3, mass_kg: 0.4}
