<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uam_common</name>
  <version>0.1.0</version>
  <description>Robot descriptions and their validator, parameter specs, realtime helpers; ROS-only helpers in uam_common.ros. Imports neither MuJoCo nor the simulator.</description>
  <maintainer email="dev@uam.example.org">uam developers</maintainer>
  <license>Apache-2.0</license>

    <exec_depend>ament_index_python</exec_depend>
    <exec_depend>rclpy</exec_depend>
    <exec_depend>builtin_interfaces</exec_depend>
    <exec_depend>diagnostic_msgs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
