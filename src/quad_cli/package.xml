<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_cli</name>
  <version>0.1.0</version>
  <description>The quad command line: thin subcommands (run, bag, plot, replay, param, compare, faults, laws, distribution, study, tune) over the run API of quad_bringup and the tools of quad_recording and quad_studies.</description>
  <maintainer email="quad@example.com">Quad maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>quad_common</exec_depend>
  <exec_depend>quad_recording</exec_depend>
  <exec_depend>quad_bringup</exec_depend>
  <exec_depend>quad_studies</exec_depend>

  <exec_depend>rclpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
