<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>teleop_recorder</name>
  <version>0.1.0</version>
  <description>The run recorder: every topic of a run into a rosbag2 (MCAP) bag with the run configuration.</description>
  <maintainer email="teleop@example.org">teleop maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>teleop_core</exec_depend>
  <exec_depend>teleop_runtime</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
