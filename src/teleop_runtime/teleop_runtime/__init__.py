"""The rclpy runtime the teleop nodes share.

The side node of both sides (``side_node``, with its ``sim_backend`` and ``driver_backend``), the
simulated arm driver (``arm_sim_node``), typed node parameters (``node_schema``) and their
declaration (``parameters``), the node main (``runner``), batched inputs (``inbox``), the CDR codec
(``cdr``), statistics (``run_stats``, ``link_stats``), QoS, clock and logging helpers.
"""
