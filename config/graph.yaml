# Parameters of the dexgrip graph, in the ROS 2 parameters-file format.
# `dexgrip launch` passes this file (or the one given with --params) to every
# node as --params-file; `ros2 launch dexgrip_ros dexgrip.launch.py` does the
# same. Each node reads its own section; every value here is the node's
# default, written out so there is one place to change the graph.
# Parameter meanings, units and ranges: README.md and `--ros-args` descriptors
# (`ros2 param describe` with a full ROS install).

sim_node:
  ros__parameters:
    step_hz: 1000.0              # physics rate [Hz]
    samples_per_tick: 10         # physics steps per control tick and TaxelArray
    lockstep: false              # true: advance only when the controller answers
    real_time_factor: 1.0        # free-running speed, 0 = as fast as possible
    seed: 0                      # sensor and vision noise
    sensor_noise_n: 0.0002       # taxel sensor noise [N]: the estimators' 0.2 mN sensor
    object.material: plastic     # the object spawned at start
    object.mass_kg: 0.2          # [kg]

afferent_node:
  ros__parameters:
    seed: 0                      # afferent noise

estimator_node:
  ros__parameters:
    slip_model: ""               # '' = the committed models/slip-loop.pt
    friction_model: ""           # '' = models/friction-grasp.pt, "none" = no friction
    onset_threshold: 0.0         # slip onset share, 0 = the model's own

memory_node:
  ros__parameters:
    memory_weight: 0.95          # k of new = k*old + (1-k)*last

controller_node:
  ros__parameters:
    controller: phase            # phase (ours), fixed_high, fixed_low, oracle (baselines)
    stall_timeout_s: 2.0         # a tick not complete within this wall time aborts the goal
    graph_timeout_s: 5.0         # a goal waits this long for the graph's hops to match
    memory_timeout_s: 2.0        # longest wait for a memory service
    require_estimates: true      # wait for estimator_node's slip estimate every tick
    require_friction: true       # and for its friction estimate at the preload's end
