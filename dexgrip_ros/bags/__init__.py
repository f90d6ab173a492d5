"""MCAP bags in the rosbag2 layout, written and read without rosbag2.

The core here knows no rclpy: message definitions from the ament index
(:mod:`.definitions`), QoS profiles in rosbag2's YAML (:mod:`.qos`), the bag
writer with its ``metadata.yaml`` (:mod:`.writer`), reading, ``bag info`` and
``bag repair`` (:mod:`.reader`, :mod:`.repair`) and the grip-lift figure
(:mod:`.plot`). The ROS shells are ``dexgrip_ros.recorder_node`` (records every
topic) and :mod:`.replay` (republishes a bag).
"""
