# Taxel forces of one fingertip pad, for one or more consecutive samples: what a
# tactile sensor measures, nothing more. Contact and slip are for estimators to infer;
# the simulator's answers are on sim/ground_truth/<digit>/taxels (TaxelGroundTruth).
#
# The pad is a rows x cols grid at pitch_m spacing, centred on the fingertip apex.
# Pad frame: x along the columns (up the grip face: the load direction), y along the
# rows, z the pad's outward normal
# (towards the object). Forces are those the object exerts on each taxel.
# Arrays are flattened row-major per sample:
#   index = (sample * rows + row) * cols + col,  length = num_samples * rows * cols.

std_msgs/Header header        # stamp: sim time of the first sample; frame_id: "<digit>_pad"
uint64 tick                   # control tick these samples belong to (0 after each scene reset)
string digit                  # "thumb" or "finger"
uint32 rows                   # taxel rows (along y)
uint32 cols                   # taxel columns (along x)
float64 pitch_m               # taxel spacing [m]
float64 sample_period_s       # time between consecutive samples [s]
uint32 num_samples            # samples in this message (>= 1)
float32[] normal_n            # normal force per taxel [N], compressive positive; includes the
                              # simulated sensor noise, so free taxels read a few 0.1 mN of
                              # either sign
float32[] shear_x_n           # tangential force along pad x [N]
float32[] shear_y_n           # tangential force along pad y [N]
