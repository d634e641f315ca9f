<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>teleop_lmi</name>
  <version>0.1.0</version>
  <description>Offline delay certificate of the teleoperation loop: sound decay-rate LMI, exact spectrum, the paper LMI for comparison.</description>
  <maintainer email="teleop@example.org">teleop maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>teleop_core</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-cvxpy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
