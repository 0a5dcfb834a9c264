"""Launch the radar_enhancer node (and optionally RViz) with the shipped parameters.

    ros2 launch radar_diffusion_ros enhancer.launch.py radar_topic:=/radar/points \
        odom_topic:=/odom rviz:=true

Needs a full ROS 2 install (launch and launch_ros are not on PyPI).
"""

from __future__ import annotations

from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

PACKAGE = "radar_diffusion_ros"


def generate_launch_description() -> LaunchDescription:
    share = FindPackageShare(PACKAGE)
    args = [
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution([share, "config", "enhancer.yaml"]),
            description="node parameters (config/enhancer.yaml)",
        ),
        DeclareLaunchArgument("namespace", default_value="", description="node namespace"),
        DeclareLaunchArgument("radar_topic", default_value="radar/points"),
        DeclareLaunchArgument("odom_topic", default_value="odom"),
        DeclareLaunchArgument("output_topic", default_value="radar/enhanced_points"),
        DeclareLaunchArgument("use_sim_time", default_value="false"),
        DeclareLaunchArgument("rviz", default_value="false", description="also start RViz"),
    ]
    enhancer = Node(
        package=PACKAGE,
        executable="enhancer",
        name="radar_enhancer",
        namespace=LaunchConfiguration("namespace"),
        output="screen",
        parameters=[
            LaunchConfiguration("params_file"),
            {"use_sim_time": LaunchConfiguration("use_sim_time")},
        ],
        remappings=[
            ("radar/points", LaunchConfiguration("radar_topic")),
            ("odom", LaunchConfiguration("odom_topic")),
            ("radar/enhanced_points", LaunchConfiguration("output_topic")),
        ],
    )
    rviz = Node(
        package="rviz2",
        executable="rviz2",
        name="rviz2",
        arguments=["-d", PathJoinSubstitution([share, "config", "enhancer.rviz"])],
        condition=IfCondition(LaunchConfiguration("rviz")),
        output="log",
    )
    return LaunchDescription([*args, enhancer, rviz])
