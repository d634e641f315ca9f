"""ROS 2 launch file: the same nodes with the same parameters as ``teleop-launch``.

For machines with a full ROS 2 install (``ros2 launch``, ``launch_ros``; not installable in this
workspace's venv, where ``teleop-launch`` does the same job)::

    ros2 launch src/teleop_bringup/launch/teleop.launch.py config:=config/teleop.yaml \
        gains:=baseline bag:=run1

The LMI gate runs first, as in ``teleop-launch``: uncertified delays stop the launch unless
``force:=true``. Without the launcher's after-discovery handshake, every timed node gets the same
``start_time_ns`` = launch time + ``startup`` seconds.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from teleop_bringup.dds_profile import PROFILE_ENV, resolve_dds_profile
from teleop_bringup.launcher import certify_config, run_custom_data
from teleop_core.config import load_config
from teleop_runtime.runner import RT_PRIORITY_ENV

_DEFAULT_CONFIG = str(Path(__file__).resolve().parent.parent / 'config' / 'teleop.yaml')


def _nodes(context: Any) -> list[Node]:
    """Certify the delays, then describe every node process."""
    arg = {name: LaunchConfiguration(name).perform(context)
           for name in ('config', 'gains', 'arm', 'bag', 'force', 'startup',
                        'realtime_priority', 'transport', 'dds_profile')}
    config = load_config(arg['config'], gains=arg['gains'] or None)
    gate = certify_config(config)
    forced = arg['force'].lower() in ('1', 'true', 'yes')
    if not gate.certified and not forced:
        msg = f'the configured delays are not certified: {gate.message} (force:=true to run)'
        raise RuntimeError(msg)
    start_ns = time.time_ns() + round(float(arg['startup']) * 1e9)
    shared: list[Any] = [arg['config'], {'gains': config.gains}]
    timed = [*shared, {'start_time_ns': start_ns}]
    profile, _ = resolve_dds_profile(arg['dds_profile'] or None, arg['config'], os.environ)
    rt_env = {RT_PRIORITY_ENV: arg['realtime_priority'],
              'FASTDDS_BUILTIN_TRANSPORTS': arg['transport']}
    if profile is not None:  # with 'none', a profile set in the environment still applies
        rt_env[PROFILE_ENV] = str(profile)
    custom = run_custom_data(config, arg['config'], gate, profile, 'ros2 launch')
    nodes = [
        Node(package='teleop_recorder', executable='recorder', name='recorder',
             parameters=[*timed, {'bag': arg['bag'], 'custom_data': custom}],
             additional_env=rt_env,
             output='screen'),
        Node(package='teleop_channel', executable='channel', name='channel',
             parameters=shared, additional_env=rt_env, output='screen'),
        Node(package='teleop_slave', executable='slave', name='slave',
             parameters=[*timed, {'arm': arg['arm']}], additional_env=rt_env, output='screen'),
        Node(package='teleop_master', executable='master', name='master',
             parameters=[*timed, {'arm': arg['arm']}], additional_env=rt_env, output='screen'),
        Node(package='teleop_master', executable='operator', name='operator',
             parameters=timed, additional_env=rt_env, output='screen'),
    ]
    if arg['arm'] == 'driver':
        nodes += [
            Node(package='teleop_master', executable='arm_sim', name='master_arm',
                 parameters=timed, additional_env=rt_env, output='screen'),
            Node(package='teleop_slave', executable='arm_sim', name='slave_arm',
                 parameters=timed, additional_env=rt_env, output='screen'),
        ]
    return nodes


def generate_launch_description() -> LaunchDescription:
    """Launch arguments and the nodes."""
    args = [
        DeclareLaunchArgument('config', default_value=_DEFAULT_CONFIG,
                              description='ROS 2 parameter file of the scenario'),
        DeclareLaunchArgument('gains', default_value='',
                              description="gain preset (low | baseline | high); '' = the file's"),
        DeclareLaunchArgument('arm', default_value='sim', description='sim | driver'),
        DeclareLaunchArgument('bag', default_value='teleop_bag',
                              description='directory of the new bag (must not exist)'),
        DeclareLaunchArgument('force', default_value='false',
                              description='run even when the delays are not certified'),
        DeclareLaunchArgument('startup', default_value='5.0',
                              description='seconds from launch to the scenario start'),
        DeclareLaunchArgument('realtime_priority', default_value='10',
                              description='SCHED_RR priority of the timed nodes (0 = normal)'),
        DeclareLaunchArgument('transport', default_value='DEFAULT',
                              description='Fast DDS builtin transport (DEFAULT | UDPv4 | SHM; '
                              'UDPv4 and SHM take effect only when ROS_AUTOMATIC_DISCOVERY_RANGE '
                              'is not LOCALHOST)'),
        DeclareLaunchArgument('dds_profile', default_value='',
                              description="Fast DDS XML profile of the nodes; '' = the one in "
                              "the environment, else fastdds.xml beside config; 'none' = Fast "
                              'DDS defaults'),
    ]
    return LaunchDescription([*args, OpaqueFunction(function=_nodes)])
