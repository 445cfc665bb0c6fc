<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the quadrotor graph: launching and supervising its processes (graph_run and the run API), DDS isolation, process layouts and hosts, the composed container, the in-process oracle, parameter and scenario files.</description>
  <maintainer email="quad@example.com">Quad maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>quad_common</exec_depend>
  <exec_depend>quad_recording</exec_depend>
  <exec_depend>quad_plant</exec_depend>
  <exec_depend>quad_reference</exec_depend>
  <exec_depend>quad_altitude_ctrl</exec_depend>
  <exec_depend>quad_position_ctrl</exec_depend>
  <exec_depend>quad_attitude_ctrl</exec_depend>
  <exec_depend>quad_observer</exec_depend>
  <exec_depend>quad_viz</exec_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <!-- mcap, mcap-ros2-support and rosbags have no rosdep keys: they come from requirements.txt. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
