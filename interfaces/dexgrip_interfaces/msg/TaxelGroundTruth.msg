# Simulator ground truth of one fingertip pad's contact, for the samples of the
# TaxelArray with the same digit and tick (same header, grid and sample count).
# For the recorder, datasets and scoring only: no estimator or controller may read it.
#
# Per-taxel arrays are flattened like TaxelArray's:
#   index = (sample * rows + row) * cols + col,  length = num_samples * rows * cols;
# per-sample arrays have num_samples entries.

std_msgs/Header header        # stamp: sim time of the first sample; frame_id: "<digit>_pad"
uint64 tick                   # control tick (as the TaxelArray's)
string digit                  # "thumb" or "finger"
uint32 rows                   # taxel rows (along pad y)
uint32 cols                   # taxel columns (along pad x)
float64 sample_period_s       # time between consecutive samples [s]
uint32 num_samples            # samples in this message (>= 1)
uint8[] contact               # per taxel: 1 where it touches the object, else 0
uint8[] slipping              # per taxel: 1 where the contact is sliding (slip zone), else 0
float32[] slip_share          # per sample: slipping taxels / contact taxels, in [0, 1] (0 free)
float64[] contact_normal_n    # per sample: total normal force of the contact [N], >= 0
float64[] tangential_x_n      # per sample: total tangential force along pad x [N]
float64[] tangential_y_n      # per sample: total tangential force along pad y [N]
