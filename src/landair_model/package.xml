<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>landair_model</name>
  <version>0.1.0</version>
  <description>The landair robot model shared by the simulator and the controllers: validated parameters, arm geometry and inertia, the ground-effect and tire laws, terrain, the command types and the mode enum. Pure Python, no rclpy.</description>
  <maintainer email="maintainers@landair.dev">landair maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
