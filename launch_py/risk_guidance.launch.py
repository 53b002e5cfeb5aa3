"""Starts global_planner_node and mpc_node with the parameters in config/, and with
`with_bridge:=true` the mavlink_bridge to an autopilot.

    ros2 launch launch_py/risk_guidance.launch.py \
        params_file:=config/params.yaml dem:=/data/N39W106.tif namespace:=uav1 use_sim_time:=false
    ros2 launch launch_py/risk_guidance.launch.py with_bridge:=true autopilot:=ardupilot \
        mavlink_url:=udpin:0.0.0.0:14550

The node executables are the cargo binaries (target/release/ by default, or `bin_dir:=`); the
interface package risk_guidance_msgs must be built and sourced (colcon build in msg/).
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def generate_launch_description():
    params_file = LaunchConfiguration("params_file")
    dem = LaunchConfiguration("dem")
    namespace = LaunchConfiguration("namespace")
    use_sim_time = LaunchConfiguration("use_sim_time")
    bin_dir = LaunchConfiguration("bin_dir")
    overrides = {"dem": dem, "use_sim_time": use_sim_time}
    bridge_overrides = {"mavlink_url": LaunchConfiguration("mavlink_url"),
                        "autopilot": LaunchConfiguration("autopilot")}
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=os.path.join(ROOT, "config", "params.yaml"),
                              description="ROS 2 params file for both nodes"),
        DeclareLaunchArgument("dem", default_value="",
                              description="GeoTIFF DEM replacing the scenario terrain ('' = keep)"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of both nodes"),
        DeclareLaunchArgument("use_sim_time", default_value="false", description="follow /clock"),
        DeclareLaunchArgument("with_bridge", default_value="false",
                              description="also start mavlink_bridge (GuidanceCommand -> MAVLink)"),
        DeclareLaunchArgument("mavlink_url", default_value="udpin:127.0.0.1:14550",
                              description="the bridge's MAVLink endpoint (udpin:HOST:PORT or udpout:HOST:PORT)"),
        DeclareLaunchArgument("autopilot", default_value="ardupilot", description="ardupilot or px4"),
        DeclareLaunchArgument("bin_dir", default_value=os.path.join(ROOT, "target", "release"),
                              description="directory of the cargo-built node binaries"),
        Node(
            executable=PathJoinSubstitution([bin_dir, "global_planner_node"]),
            name="global_planner_node",
            namespace=namespace,
            parameters=[params_file, overrides],
            output="screen",
        ),
        Node(
            executable=PathJoinSubstitution([bin_dir, "mpc_node"]),
            name="mpc_node",
            namespace=namespace,
            parameters=[params_file, overrides],
            output="screen",
        ),
        Node(
            executable=PathJoinSubstitution([bin_dir, "mavlink_bridge"]),
            name="mavlink_bridge",
            namespace=namespace,
            parameters=[params_file, overrides, bridge_overrides],
            output="screen",
            condition=IfCondition(LaunchConfiguration("with_bridge")),
        ),
    ])
