cmake_minimum_required(VERSION 3.16)
project(uam_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ActuatorFault.msg"
  "msg/ControllerCommand.msg"
  "msg/ControllerStatus.msg"
  "msg/SupervisorState.msg"
  "srv/InjectFault.srv"
  "srv/ResetSim.srv"
  "action/Regulate.action"
  "action/TrackTrajectory.action"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
