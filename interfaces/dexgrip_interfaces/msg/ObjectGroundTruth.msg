# Simulator ground truth of the object, published at the end of every tick.
# For the recorder, datasets and scoring only: no estimator or controller may read it.

std_msgs/Header header        # stamp: sim time at the end of the tick; frame_id: "world"
uint64 tick                   # control tick that ended here
geometry_msgs/Pose pose       # geometric centre [m] and orientation (unit quaternion x, y, z, w) in
                              # the world frame (table top at z = 0: at rest z = half the height)
bool table_contact            # the object touches the table
float64 table_normal_n        # the table's normal force on the object [N], >= 0
float64 mu_static_thumb       # static friction coefficient of the thumb's grip face [-]
float64 mu_static_finger      # static friction coefficient of the finger's grip face [-]
float64 mu_dynamic_thumb      # dynamic friction coefficient of the thumb's grip face [-]
float64 mu_dynamic_finger     # dynamic friction coefficient of the finger's grip face [-]
float64 mass_kg               # the object's mass [kg]
