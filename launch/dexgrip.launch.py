"""The dexgrip graph for ``ros2 launch`` (a full ROS 2 Jazzy install).

    ros2 launch dexgrip_ros dexgrip.launch.py
    ros2 launch dexgrip_ros dexgrip.launch.py params_file:=my.yaml record:=/tmp/lift_bag
    ros2 launch dexgrip_ros dexgrip.launch.py respawn:=true

The same nodes, in the same start order and with the same parameters file
(``config/graph.yaml``) as ``dexgrip launch``, which is the launcher for plain
pip installs (launch and launch_ros are not on PyPI). The node list comes from
:data:`dexgrip_ros.nodes.GRAPH`, so the two launchers cannot drift apart.
One difference: ros2 launch signals every node at once on Ctrl-C, where
``dexgrip launch`` stops them one by one (the recorder last).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from dexgrip_ros.nodes import GRAPH, RECORDER


def generate_launch_description() -> LaunchDescription:
    """Every graph node with the shared parameters file; the recorder on request."""
    share = get_package_share_directory("dexgrip_ros")
    params = LaunchConfiguration("params_file")
    record = LaunchConfiguration("record")
    respawn = LaunchConfiguration("respawn")
    actions = [
        DeclareLaunchArgument("params_file",
                              default_value=os.path.join(share, "config", "graph.yaml"),
                              description="ROS 2 parameters file for every node"),
        DeclareLaunchArgument("record", default_value="",
                              description="bag directory to record every topic to ('' = off)"),
        DeclareLaunchArgument("respawn", default_value="false",
                              description="restart nodes that exit"),
        Node(package="dexgrip_ros", executable=RECORDER.name, name=RECORDER.name,
             parameters=[params, {"output": record}], output="screen",
             condition=IfCondition(PythonExpression(["'", record, "' != ''"]))),
    ]
    actions += [Node(package="dexgrip_ros", executable=entry.name, name=entry.name,
                     parameters=[params], output="screen", respawn=respawn)
                for entry in GRAPH]
    return LaunchDescription(actions)
