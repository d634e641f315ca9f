<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>teleop_channel</name>
  <version>0.1.0</version>
  <description>The delay channel between master and slave: each side's joint states delivered to the other side after the configured delay.</description>
  <maintainer email="teleop@example.org">teleop maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>teleop_core</exec_depend>
  <exec_depend>teleop_runtime</exec_depend>
  <exec_depend>teleop_lmi</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
