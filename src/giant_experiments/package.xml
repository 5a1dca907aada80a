<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>giant_experiments</name>
  <version>0.2.0</version>
  <description>GIANT experiments: networks and PPO training (torch), the baselines, the evaluation harness and the results table.</description>
  <maintainer email="dev@giant-nav.example">GIANT developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>giant_common</exec_depend>
  <exec_depend>giant_sim</exec_depend>
  <exec_depend>giant_planner</exec_depend>
  <exec_depend>giant_tracker</exec_depend>
  <exec_depend>giant_local_nav</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
