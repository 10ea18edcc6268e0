<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hct_rov</name>
  <version>0.1.0</version>
  <description>Hybrid cable-thruster ROV (HCT-ROV): quintic planning, QP cable/thruster allocation, forward-kinetostatics pose estimation and a mock winch/T200 hardware simulator.</description>
  <maintainer email="hct-rov@example.org">hct_rov maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- The compiled core (hct_rov_control/native): pybind11, and the headers of Eigen,
       pinocchio and proxsuite. -->
  <build_depend>pybind11-dev</build_depend>
  <build_depend>python3-pybind11</build_depend>
  <build_depend>eigen</build_depend>
  <build_depend>proxsuite</build_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>hct_rov_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Not in rosdep's default keys on every platform: pip install proxsuite pin rosbags. -->
  <depend>pinocchio</depend>
  <exec_depend>proxsuite</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
