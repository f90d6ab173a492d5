# Friction coefficient of one digit's contact, estimated at first touch.

std_msgs/Header header        # stamp: sim time at the end of the preload window
uint64 tick                   # control tick at the end of the preload window
string digit                  # "thumb" or "finger"
float64 mu                    # friction coefficient estimated from FA-I responses [-]
float64 force_ratio           # slip ratio GF/LF = 1/mu implied by the estimate [-]
float64 mu_memory             # value recalled from memory, NaN if none [-]
float64 mu_fused              # k*network + (1-k)*memory (thesis Alg. 2) [-]
