"""``teleop-launch``: certify, start every node as its own process, run, stop in order, report.

::

    teleop-launch --config config/teleop.yaml [--gains NAME] [--duration S] [--bag DIR] [--force]

1. The configuration is loaded and validated (exit 2 on a bad value, naming the key), and so is
   the Fast DDS profile of the nodes (exit 2 on a bad file).
2. The configured delays are certified with ``teleop_lmi.certify(config, condition='sound')``;
   a configuration that is not certified is refused before any node starts (exit 1, the verdict
   printed). ``--force`` starts anyway, with a loud warning that is also stored in the bag's
   ``custom_data``.
3. Every node starts as its own OS process (``python -m <module>``, the same ``main()`` the
   ``ros2 run`` entry point calls) on an isolated ``ROS_DOMAIN_ID`` with discovery limited to
   localhost, all sharing one scenario start time set after discovery.
4. It runs for the duration, then stops the nodes in order (operator, sides, arms, channel,
   recorder) with SIGINT, escalating to SIGTERM and SIGKILL of the process group. If a node
   dies, the rest are stopped and the exit code is 3, naming the node. SIGINT, SIGTERM or
   SIGHUP stop the run the same way (exit 128 + the signal); a repeated one kills the nodes
   still running at once, but the recorder is always stopped last and cleanly, so the bag is
   closed (:mod:`teleop_bringup.stop_signals`).
5. It prints the run's metrics (``teleop_core.report.scan_bag`` on the recorded joint_states)
   and the link statistics of every node, and stores them as ``teleop_run.json`` next to the
   bag.

``--diagnostics`` makes it a measurement run: a host-stall monitor runs alongside the nodes and
its findings go into the report, and the measurement options (``--transport``, ``--compare``,
``--lead``, ``--arm-latency``) are accepted. The steps are :mod:`teleop_bringup.steps`, the
command line :mod:`teleop_bringup.cli`.
"""

from __future__ import annotations

from teleop_bringup.cli import EXIT_CONFIG, EXIT_DIED, EXIT_REFUSED, EXIT_STOP, main

__all__ = ['EXIT_CONFIG', 'EXIT_DIED', 'EXIT_REFUSED', 'EXIT_STOP', 'main']

if __name__ == '__main__':
    raise SystemExit(main())
