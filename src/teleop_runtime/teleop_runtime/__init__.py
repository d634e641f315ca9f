"""The rclpy runtime the teleop nodes share.

The side node of both sides, the simulated arm driver, parameter declaration, the node main,
the CDR codec and batched inputs.
"""
