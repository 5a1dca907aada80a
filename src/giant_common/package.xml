<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>giant_common</name>
  <version>0.2.0</version>
  <description>Common base of the GIANT stack: one configuration loader, the robot constants, ROS helpers (QoS, namespaces, node main, executor), atomic writes, DDS domain claims.</description>
  <maintainer email="dev@giant-nav.example">GIANT developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
