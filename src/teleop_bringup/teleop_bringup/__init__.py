"""Bringup of the bilateral teleoperator: the teleop-launch supervisor, launch file, configs."""
