rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 6916056602
  starting_time:
    nanoseconds_since_epoch: 1797641564089924479
  message_count: 9114
  topics_with_message_count:
  - topic_metadata:
      name: /sim/scene_reset
      type: std_msgs/msg/Header
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01
    message_count: 2
  - topic_metadata:
      name: /vision/percept
      type: dexgrip_interfaces/msg/ObjectPercept
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_cdcc656eb5bd4d3e8a06018a1b47090288d6f2b090de7ee5d818dcd1ceaea09b
    message_count: 2
  - topic_metadata:
      name: /grip/command
      type: dexgrip_interfaces/msg/GripCommand
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5c06b760b63dd8820c02cd0dc303c1096432e5e2625a85fec7ec8ea967c7566d
    message_count: 759
  - topic_metadata:
      name: /fingertip/finger/wrench
      type: geometry_msgs/msg/WrenchStamped
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
    message_count: 759
  - topic_metadata:
      name: /fingertip/thumb/wrench
      type: geometry_msgs/msg/WrenchStamped
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
    message_count: 759
  - topic_metadata:
      name: /sim/ground_truth/finger/taxels
      type: dexgrip_interfaces/msg/TaxelGroundTruth
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_496c4e68745db99850eed7de327f9ddcf5303c2845ee9a30e35a45b8664a56b9
    message_count: 759
  - topic_metadata:
      name: /sim/ground_truth/object
      type: dexgrip_interfaces/msg/ObjectGroundTruth
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_3a2dffd541f804c17263eedd62eed299be3041647d8def91c330ac1ed519364b
    message_count: 759
  - topic_metadata:
      name: /sim/ground_truth/thumb/taxels
      type: dexgrip_interfaces/msg/TaxelGroundTruth
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_496c4e68745db99850eed7de327f9ddcf5303c2845ee9a30e35a45b8664a56b9
    message_count: 759
  - topic_metadata:
      name: /clock
      type: rosgraph_msgs/msg/Clock
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
    message_count: 759
  - topic_metadata:
      name: /tactile/thumb/spikes
      type: dexgrip_interfaces/msg/AfferentSpikes
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_8d4d8ddad29b55e66eb2db7548e6dffe1bf69ba33b026be3e351550f05ca6cac
    message_count: 759
  - topic_metadata:
      name: /tactile/finger/spikes
      type: dexgrip_interfaces/msg/AfferentSpikes
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_8d4d8ddad29b55e66eb2db7548e6dffe1bf69ba33b026be3e351550f05ca6cac
    message_count: 759
  - topic_metadata:
      name: /estimation/thumb/slip
      type: dexgrip_interfaces/msg/SlipEstimate
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5fc4406296b27227ed782ca887d11f5b1e535ad7a3802294dbb2a2bc94274089
    message_count: 759
  - topic_metadata:
      name: /estimation/finger/slip
      type: dexgrip_interfaces/msg/SlipEstimate
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5fc4406296b27227ed782ca887d11f5b1e535ad7a3802294dbb2a2bc94274089
    message_count: 759
  - topic_metadata:
      name: /controller/state
      type: dexgrip_interfaces/msg/GraspState
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_9be9eec8d08fdd882ea57140999ceecbf6a74fd574421a0be943db0285137d53
    message_count: 759
  - topic_metadata:
      name: /estimation/thumb/friction
      type: dexgrip_interfaces/msg/FrictionEstimate
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_a56ce28ed7a4a35ddcad088d8bcfbf208f6f9b43d9105ecd55284ebfedc6ee75
    message_count: 1
  - topic_metadata:
      name: /estimation/finger/friction
      type: dexgrip_interfaces/msg/FrictionEstimate
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_a56ce28ed7a4a35ddcad088d8bcfbf208f6f9b43d9105ecd55284ebfedc6ee75
    message_count: 1
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - closed_loop_lift_0.mcap
  files:
  - path: closed_loop_lift_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797641564089924479
    duration:
      nanoseconds: 6916056602
    message_count: 9114
  custom_data: {}
  ros_distro: jazzy
