"""Plant + controller with the case-study parameters:  ros2 launch amb_plant touchdown.launch.py [mode:=realtime]"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    params = os.path.join(get_package_share_directory("amb_plant"), "config", "nodes.yaml")
    mode = LaunchConfiguration("mode")
    # the controller's QoS matches the plant's mode (internal mode does not use the controller)
    controller_mode = PythonExpression(["'realtime' if '", mode, "' == 'realtime' else 'lockstep'"])
    return LaunchDescription([
        DeclareLaunchArgument("mode", default_value="lockstep", description="lockstep, realtime or internal"),
        Node(package="amb_plant", executable="plant", name="plant", output="screen",
             parameters=[params, {"mode": mode}]),
        Node(package="amb_plant", executable="controller", name="controller", output="screen",
             parameters=[params, {"mode": controller_mode}]),
    ])
