# Share of one digit's contact that is slipping (incipient slip), as estimated from what
# the hand senses. The simulator's truth is on sim/ground_truth/<digit>/taxels, never here.

std_msgs/Header header        # stamp: sim time of the newest sample used
uint64 tick                   # control tick of the newest sample used (as its TaxelArray)
string digit                  # "thumb" or "finger"
float64 slip_share            # estimated slipping taxels / contact taxels, in [0, 1]
uint32 contact_taxels         # taxels the estimator takes to be in contact (inferred from
                              # their normal force) in the newest sample
bool onset                    # slip_share crossed the estimator's onset threshold this tick
