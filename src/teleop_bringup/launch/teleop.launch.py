"""ROS 2 launch file: the nodes of ``teleop-launch``, from the same plan.

For machines with a full ROS 2 install (``ros2 launch``, ``launch_ros``; not installable in this
workspace's venv, where ``teleop-launch`` does the same job)::

    ros2 launch src/teleop_bringup/launch/teleop.launch.py config:=config/teleop.yaml \
        gains:=baseline bag:=run1

The nodes, their parameters and their environment come from
:func:`teleop_bringup.plan.node_plan`, as in ``teleop-launch``. The LMI gate runs first:
uncertified delays stop the launch unless ``force:=true``. The compiled kernels are then loaded
(compiled after a fresh build) into the on-disk cache, as ``teleop-launch`` does, so that the
sides do not compile past the start. Without the launcher's after-discovery handshake, every
timed node gets the same ``start_time_ns`` = that moment + ``startup`` seconds, or the
``start_time_ns:=`` given.

``site:=master|slave`` starts one site's nodes only, selected by the same plan as
``teleop-launch --site`` (``channel_at:=``, ``recorder_at:=``), with ``discovery:=subnet``
(``peers:=HOST[,HOST]``) or ``discovery:=server`` (``peers:=HOST:PORT`` of a discovery server
you run). Give both hosts the same ``start_time_ns:=``: the launch file has no hand-over.

The launch is all or nothing, as ``teleop-launch`` is: when any node exits (it died, or was
killed) the whole launch shuts down, and so it does when the scenario has ended (startup +
duration + ``_END_MARGIN``), so that no side runs on with a dead peer or a dead channel.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from launch.actions import (
    DeclareLaunchArgument,
    OpaqueFunction,
    Shutdown,
    TimerAction,
    UnsetEnvironmentVariable,
)
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from teleop_bringup.dds_env import DEFAULT_TRANSPORT, TRANSPORTS, Discovery, dds_environment
from teleop_bringup.dds_profile import resolve_dds_profile
from teleop_bringup.errors import NotCertifiedError
from teleop_bringup.gate import certify_config, driver_command, run_custom_data
from teleop_bringup.keystore import secure_plan
from teleop_bringup.plan import PlanOptions, node_plan, param_args
from teleop_bringup.sites import (
    DEFAULT_CHANNEL_AT,
    DISCOVERY,
    SITE_ALL,
    SITE_CHOICES,
    SITES,
    check_site_options,
    default_discovery,
    parse_peers,
)
from teleop_core.config import load_config
from teleop_core.stepper import warm_kernels

_DEFAULT_CONFIG = str(Path(__file__).resolve().parent.parent / 'config' / 'teleop.yaml')
_ARGS = ('config', 'gains', 'duration', 'arm', 'bag', 'force', 'startup', 'realtime_priority',
         'transport', 'dds_profile', 'site', 'channel_at', 'recorder_at', 'discovery', 'peers',
         'start_time_ns', 'keystore')
_END_MARGIN = 1.0
"""s after the scenario end before the shutdown: the last samples reach the bag."""


def _nodes(context: Any) -> list[Any]:
    """Certify the delays, then describe every node process (after the variables to unset)."""
    arg = {name: LaunchConfiguration(name).perform(context) for name in _ARGS}
    gains = arg['gains'] or None
    duration = float(arg['duration']) if arg['duration'] else None
    config = load_config(arg['config'], gains=gains, duration=duration)
    gate = certify_config(config, arm=arg['arm'], driver_command=driver_command(arg['config']))
    if not gate.certified and arg['force'].lower() not in ('1', 'true', 'yes'):
        raise NotCertifiedError(f'the configured delays are not certified: {gate.message} '
                                '(force:=true to run)')
    profile, _ = resolve_dds_profile(arg['dds_profile'] or None, arg['config'], os.environ)
    dds = dds_environment(arg['transport'], profile, os.environ, _discovery(arg))
    # As teleop-launch does: the kernels loaded (or compiled) once here, before the start time
    # is fixed, so that the sides find them in the cache instead of compiling past the start.
    warm_kernels(config)
    start = int(arg['start_time_ns']) if arg['start_time_ns'] else \
        time.time_ns() + round(float(arg['startup']) * 1e9)
    plan, _ = secure_plan(node_plan(PlanOptions(
        bag=arg['bag'], custom_data=run_custom_data(config, arg['config'], gate, profile,
                                                    'ros2 launch'),
        arm=arg['arm'], gains=gains, duration=duration, start_time_ns=start,
        realtime_priority=int(arg['realtime_priority']), env=dds.values, site=arg['site'],
        channel_at=arg['channel_at'], recorder_at=arg['recorder_at'])), arg['keystore'])
    unset: list[Any] = [UnsetEnvironmentVariable(name) for name in dds.unset]
    # The parameter file, then the node's values as -p <node>:<key>:= arguments, all in
    # ros_arguments: rcl lets the later one win, and launch_ros puts its parameters (a dict is
    # written under /**, which a node's own file section beats) after the ros_arguments.
    nodes = [Node(package=n.package, executable=n.executable, name=n.name,
                  ros_arguments=['--params-file', arg['config'], *param_args(n)],
                  additional_env=n.env,
                  output='screen', on_exit=Shutdown(reason=f"node '{n.name}' exited"))
             for n in plan]
    end = TimerAction(period=max(0.0, (start - time.time_ns()) / 1e9) + config.duration +
                      _END_MARGIN,
                      actions=[Shutdown(reason='the scenario has ended')])
    return [*unset, *nodes, end]


def _discovery(arg: dict[str, str]) -> Discovery:
    """The discovery of the nodes, checked as ``teleop-launch`` checks its options.

    :raises SiteOptionError: a combination that cannot work (localhost for one site, ...).
    """
    mode = arg['discovery'] or default_discovery(arg['site'])
    peers = parse_peers(arg['peers'] or None)
    # As the site that does not coordinate: the launch file starts no discovery server.
    check_site_options(arg['site'], mode, peers, coordinator=False, clock_options=False)
    return Discovery(mode, peers, explicit=bool(arg['discovery']))


def generate_launch_description() -> LaunchDescription:
    """Launch arguments and the nodes."""
    args = [
        DeclareLaunchArgument('config', default_value=_DEFAULT_CONFIG,
                              description='ROS 2 parameter file of the scenario'),
        DeclareLaunchArgument('gains', default_value='',
                              description="gain preset (low | baseline | high); '' = the file's"),
        DeclareLaunchArgument('duration', default_value='',
                              description="run length, s; '' = the file's scenario.duration"),
        DeclareLaunchArgument('arm', default_value='sim', description='sim | driver'),
        DeclareLaunchArgument('bag', default_value='teleop_bag',
                              description='directory of the new bag (must not exist)'),
        DeclareLaunchArgument('force', default_value='false',
                              description='run even when the delays are not certified'),
        DeclareLaunchArgument('startup', default_value='5.0',
                              description='seconds from launch to the scenario start'),
        DeclareLaunchArgument('realtime_priority', default_value='10',
                              description='SCHED_RR priority of every node (0 = normal)'),
        DeclareLaunchArgument('transport', default_value=DEFAULT_TRANSPORT,
                              description=f"Fast DDS builtin transport ({' | '.join(TRANSPORTS)}"
                              "; 'default': what rmw_fastrtps picks)"),
        DeclareLaunchArgument('dds_profile', default_value='',
                              description="Fast DDS XML profile of the nodes; '' = the one in "
                              "the environment, else fastdds.xml beside config; 'none' = Fast "
                              'DDS defaults'),
        DeclareLaunchArgument('site', default_value=SITE_ALL,
                              description=f"which nodes: {' | '.join(SITE_CHOICES)}"),
        DeclareLaunchArgument('channel_at', default_value=DEFAULT_CHANNEL_AT,
                              description=f"site of the channel ({' | '.join(SITES)})"),
        DeclareLaunchArgument('recorder_at', default_value='master',
                              description=f"site of the recorder ({' | '.join(SITES)})"),
        DeclareLaunchArgument('discovery', default_value='',
                              description=f"{' | '.join(DISCOVERY)}; '' = localhost for "
                              'site:=all, subnet for a site'),
        DeclareLaunchArgument('peers', default_value='',
                              description='subnet: HOST[,HOST] (ROS_STATIC_PEERS); server: '
                              'HOST:PORT of the discovery server'),
        DeclareLaunchArgument('keystore', default_value='',
                              description='SROS2 keystore (enclaves /teleop/<node>); empty: none'),
        DeclareLaunchArgument('start_time_ns', default_value='',
                              description="scenario start of the timed nodes, ns since the "
                              "epoch; '' = launch time + startup (give both sites the same)"),
    ]
    return LaunchDescription([*args, OpaqueFunction(function=_nodes)])
