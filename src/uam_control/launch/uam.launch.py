"""Start the uam stack with a full ROS 2 install: ros2 launch uam_control uam.launch.py robot:=pr

Starts sim_node, controller_node, supervisor_node and (with record:=true) recorder_node,
the same executables the experiment runner starts (which does not use launch).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    robot = LaunchConfiguration("robot")
    mode = LaunchConfiguration("mode")
    priority = LaunchConfiguration("realtime_priority")
    use_sim_time = {"use_sim_time": True}
    return LaunchDescription([
        DeclareLaunchArgument("robot", default_value="pr",
                              description="pr, pr_full, xyrr or xyrr_full"),
        DeclareLaunchArgument("mode", default_value="realtime",
                              description="realtime or lockstep"),
        DeclareLaunchArgument("realtime_priority", default_value="50",
                              description="SCHED_FIFO priority of sim_node and "
                                          "controller_node (0: normal scheduler)"),
        DeclareLaunchArgument("record", default_value="false",
                              description="also start recorder_node"),
        DeclareLaunchArgument("bag", default_value="",
                              description="recorder output directory (empty: ./bag_<time>)"),
        Node(package="uam_sim", executable="sim_node", name="sim_node", output="screen",
             parameters=[{"robot": robot, "mode": mode, "realtime_priority": priority}]),
        Node(package="uam_control", executable="controller_node", name="controller_node",
             output="screen", parameters=[
                 {"robot": robot, "realtime_priority": priority,
                  # realtime: a new law is built while the old one keeps answering
                  "build_laws_in_background": PythonExpression(
                      ["'", mode, "' == 'realtime'"])}, use_sim_time]),
        Node(package="uam_control", executable="supervisor_node", name="supervisor_node",
             output="screen", parameters=[{"robot": robot}, use_sim_time]),
        Node(package="uam_control", executable="recorder_node", name="recorder_node",
             output="screen", condition=IfCondition(LaunchConfiguration("record")),
             parameters=[{"output_dir": LaunchConfiguration("bag")}, use_sim_time]),
    ])
