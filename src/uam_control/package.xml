<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uam_control</name>
  <version>0.1.0</version>
  <description>Control core (PFL, iterative steering, DFL, fault detection; no rclpy) and the controller, supervisor and recorder nodes and experiment runner.</description>
  <maintainer email="dev@uam.example.org">uam developers</maintainer>
  <license>Apache-2.0</license>

    <exec_depend>rclpy</exec_depend>
    <exec_depend>sensor_msgs</exec_depend>
    <exec_depend>trajectory_msgs</exec_depend>
    <exec_depend>diagnostic_msgs</exec_depend>
    <exec_depend>std_msgs</exec_depend>
    <exec_depend>std_srvs</exec_depend>
    <exec_depend>uam_msgs</exec_depend>
    <exec_depend>uam_sim</exec_depend>
    <exec_depend>launch</exec_depend>
    <exec_depend>launch_ros</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
