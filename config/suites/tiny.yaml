# A tiny suite for the tests: a grippy, a slippery and a two-face object.
name: tiny
objects:
  - {name: wood_200g, material: wood, mass_kg: 0.2}
  - {name: silk_500g, material: silk, mass_kg: 0.5}
  - {name: wood_suede_faces, material: wood, material_finger: suede, mass_kg: 0.2, unknown: true}
