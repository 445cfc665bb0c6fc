<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_studies</name>
  <version>0.1.0</version>
  <description>Studies of the quadrotor graph: quad compare (the paper comparison and the held-out evaluation), Monte Carlo batches, robustness, scenario-distribution studies on Dask, gain tuning, plots.</description>
  <maintainer email="quad@example.com">Quad maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>quad_common</exec_depend>
  <exec_depend>quad_recording</exec_depend>
  <exec_depend>quad_bringup</exec_depend>
  <exec_depend>quad_plant</exec_depend>
  <exec_depend>quad_reference</exec_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-distributed</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
