<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>landair_bringup</name>
  <version>0.1.0</version>
  <description>Launch-free orchestration of the landair stack: scenarios, the mission client, the run and experiments entry points, the pure-core loop, bag metrics and reports.</description>
  <maintainer email="maintainers@landair.dev">landair maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>landair_msgs</exec_depend>
  <exec_depend>landair_model</exec_depend>
  <exec_depend>landair_common</exec_depend>
  <exec_depend>landair_sim</exec_depend>
  <exec_depend>landair_fsm</exec_depend>
  <exec_depend>landair_control</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
