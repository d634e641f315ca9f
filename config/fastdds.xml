<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the teleop nodes (Fast DDS 2.x, as in ROS 2 Jazzy; tags are camelCase).

  teleop-launch and src/teleop_bringup/launch/teleop.launch.py pass it to every node as
  FASTRTPS_DEFAULT_PROFILES_FILE; with `ros2 run`, export that variable yourself:
      export FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/config/fastdds.xml

  Why: a reliable DataWriter removes the samples that every reader has acknowledged, all at once,
  holding the writer's lock, and readers acknowledge only when the writer sends a heartbeat. With
  the default period (3 s) and a piggybacked heartbeat every few hundred samples, each
  acknowledgement released hundreds of 1 kHz samples at a time and held up the next publish on
  the same writer by 1-2 ms, at the same scenario times in every run (README, "Timing"). A 50 ms
  period keeps each release to about 50 samples. The QoS that ROS sets (reliability, history,
  depth) still come from the node parameters; this file only sets what ROS has no setting for.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="teleop_default_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>50000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
