# Specification of an object to spawn in the simulator.

string visual_id              # appearance class reported by vision
string material               # material name from the catalogue (config/materials.yaml)
geometry_msgs/Vector3 size_m  # box size x, y, z [m], each > 0
float64 mass_kg               # mass [kg], > 0; exactly 0 means "material density x volume"
float64 surface_angle_rad     # taper of the grip surfaces, in [-30 deg, +30 deg] [rad]
geometry_msgs/Vector3 com_offset_m  # centre-of-mass offset from the geometric centre [m]
float64 mu_override           # if > 0, friction used instead of the material's [-]
string material_finger        # the finger face's material when it differs from the thumb's
                              # ("" = the same as material)
float64 mu_override_finger    # if > 0, friction of the finger face instead of its material's
                              # (0 = as mu_override when material_finger is "") [-]
