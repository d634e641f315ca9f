"""The run recorder: every topic of a run into a rosbag2 (MCAP) bag with the run configuration."""
