<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uam_control</name>
  <version>0.1.0</version>
  <description>Control laws (PFL, iterative steering, DFL, computed torque), models, estimation and fault detection (no rclpy), and the controller and supervisor nodes. Runs without the simulator or MuJoCo.</description>
  <maintainer email="dev@uam.example.org">uam developers</maintainer>
  <license>Apache-2.0</license>

    <exec_depend>rclpy</exec_depend>
    <exec_depend>sensor_msgs</exec_depend>
    <exec_depend>trajectory_msgs</exec_depend>
    <exec_depend>diagnostic_msgs</exec_depend>
    <exec_depend>std_msgs</exec_depend>
    <exec_depend>std_srvs</exec_depend>
    <exec_depend>uam_msgs</exec_depend>
    <exec_depend>uam_common</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
