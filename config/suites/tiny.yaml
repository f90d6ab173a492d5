# A tiny suite for the tests: a light grippy object with two face materials that vision
# does not recognise, and a heavy slippery one.
name: tiny
objects:
  - {name: wood_suede_faces, material: wood, material_finger: suede, mass_kg: 0.2, unknown: true}
  - {name: silk_500g, material: silk, mass_kg: 0.5}
