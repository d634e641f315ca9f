<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>teleop_bringup</name>
  <version>0.1.0</version>
  <description>Bringup of the bilateral teleoperator: the teleop-launch supervisor, the launch file and the configurations.</description>
  <maintainer email="teleop@example.org">teleop maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>teleop_core</exec_depend>
  <exec_depend>teleop_lmi</exec_depend>
  <exec_depend>teleop_runtime</exec_depend>
  <exec_depend>teleop_master</exec_depend>
  <exec_depend>teleop_slave</exec_depend>
  <exec_depend>teleop_channel</exec_depend>
  <exec_depend>teleop_recorder</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
