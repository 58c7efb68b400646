<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>landair_control</name>
  <version>0.1.0</version>
  <description>JLT trajectory planner (ruckig), LQR auxiliary controller (python-control) and cascade PID baseline of the landair land-air robot.</description>
  <maintainer email="maintainers@landair.dev">landair maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>landair_msgs</exec_depend>
  <exec_depend>landair_model</exec_depend>
  <exec_depend>landair_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
