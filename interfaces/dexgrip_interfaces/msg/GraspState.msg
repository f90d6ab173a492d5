# State of the grip controller (thesis ch. 4 phases), published every control tick.

string PHASE_IDLE = "idle"
string PHASE_PRELOAD = "preload"
string PHASE_LOAD = "load"
string PHASE_TRANSITIONAL = "transitional"
string PHASE_STATIC = "static"
string PHASE_REPLACEMENT = "replacement"
string PHASE_UNLOADING = "unloading"
string PHASE_DONE = "done"
string PHASE_FAILED = "failed"

std_msgs/Header header        # stamp: sim time of the tick
uint64 tick                   # control tick this state answers
string phase                  # one of the PHASE_* values
float64 grip_force_n          # commanded grip (normal) force [N]
float64 load_force_thumb_n    # commanded vertical load force, thumb [N]
float64 load_force_finger_n   # commanded vertical load force, finger [N]
float64 force_ratio_thumb     # current grip:load ratio, thumb [-]
float64 force_ratio_finger    # current grip:load ratio, finger [-]
float64 estimated_weight_n    # current weight estimate [N]
string[] events               # events detected this tick ("contact", "liftoff", "slip", ...)
