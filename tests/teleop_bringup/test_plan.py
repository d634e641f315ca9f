"""The node plan: which nodes a run has, what each is given, and the order of start and stop."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from teleop_bringup.plan import PlanError, PlanOptions, node_plan, ros_args, stop_order
from teleop_runtime.runner import RT_PRIORITY_ENV

ARMS = {'master_arm', 'slave_arm'}


def _names(arm: str) -> list[str]:
    return [n.name for n in node_plan(PlanOptions(bag='bag', arm=arm))]


def test_driver_backend_adds_one_arm_sim_per_side() -> None:
    sim, driver = _names(arm='sim'), _names(arm='driver')
    assert not ARMS & set(sim)
    assert set(driver) == set(sim) | ARMS
    for node in node_plan(PlanOptions(bag='bag', arm='driver', arm_latency=0.002)):
        if node.name in ARMS:
            assert node.executable == 'arm_sim'
            assert node.package == f"teleop_{node.name.split('_')[0]}"
            assert node.parameters['command_latency'] == 0.002
        if node.name in ('master', 'slave'):
            assert node.parameters['arm'] == 'driver'


def test_unknown_arm_backend_is_refused() -> None:
    with pytest.raises(PlanError, match="arm 'robot'"):
        node_plan(PlanOptions(bag='bag', arm='robot'))


def test_recorder_starts_first_and_stops_last_operator_the_other_way() -> None:
    order = _names(arm='driver')
    assert order[0] == 'recorder'
    assert order[-1] == 'operator'
    stops = [n.name for n in stop_order(node_plan(PlanOptions(bag='bag', arm='driver')))]
    assert stops[0] == 'operator'
    assert stops[-1] == 'recorder'
    assert stops.index('master') < stops.index('channel')  # the sides stop before the channel


def test_timed_nodes_share_the_start_and_the_channel_is_not_timed() -> None:
    plan = node_plan(PlanOptions(bag='bag', arm='driver', start_time_ns=123))
    for node in plan:
        assert node.timed == (node.name != 'channel'), node.name
        assert node.parameters.get('start_time_ns') == (123 if node.timed else None), node.name


def test_scenario_values_reach_every_node_and_the_recorder_gets_the_bag(tmp_path: Path) -> None:
    plan = node_plan(PlanOptions(bag='/b', custom_data=['a=1'], gains='low', duration=4.0,
                                 overrides={'channel.forward_delay': 0.05}, stats_dir=tmp_path))
    for node in plan:
        assert node.parameters['gains'] == 'low'
        assert node.parameters['scenario.duration'] == 4.0
        assert node.parameters['channel.forward_delay'] == 0.05
        assert node.parameters['stats_file'] == str(tmp_path / f'{node.name}.json')
    (rec,) = [n for n in plan if n.name == 'recorder']
    assert rec.parameters['bag'] == '/b'
    assert rec.parameters['custom_data'] == ['a=1']
    # Without entries the recorder still gets a typed string list (an empty one has no type).
    (rec,) = [n for n in node_plan(PlanOptions(bag='/b')) if n.name == 'recorder']
    assert rec.parameters['custom_data'] == ['']
    assert all('stats_file' not in n.parameters for n in node_plan(PlanOptions(bag='/b')))


@pytest.mark.parametrize(('prio', 'env'), [(10, '10'), (150, '99'), (0, None), (-1, None)])
def test_every_node_gets_the_same_realtime_priority(prio: int, env: str | None) -> None:
    plan = node_plan(PlanOptions(bag='b', realtime_priority=prio, env={'X': '1'}))
    for node in plan:
        assert node.env.get(RT_PRIORITY_ENV) == env
        assert node.env['X'] == '1'


def test_ros_args_scope_every_value_to_its_node_and_read_back_the_same() -> None:
    values = {'gains': 'low', 'scenario.duration': 8.0, 'start_time_ns': -1,
              'channel.forward_delay': 0.1, 'scenario.anchor': 'true', 'flag': True}
    plan = node_plan(PlanOptions(bag='/tmp/a b/bag', custom_data=['k=v: "x" (y)'],
                                 gains='low', duration=8.0, overrides={
                                     'channel.forward_delay': 0.1, 'scenario.anchor': 'true',
                                     'flag': True}))
    for node in plan:
        argv = ros_args(node, '/cfg/teleop.yaml')
        assert argv[:3] == ['--ros-args', '--params-file', '/cfg/teleop.yaml']
        assert argv[3::2] == ['-p'] * len(node.parameters)
        back = {}
        for item in argv[4::2]:
            scoped, _, raw = item.partition(':=')
            node_name, _, key = scoped.partition(':')
            assert node_name == node.name
            # The ROS argument parser reads values as YAML: same value and type as planned.
            back[key] = yaml.safe_load(raw)
        assert back == node.parameters
        for key, value in values.items():
            if key != 'start_time_ns' or node.timed:
                assert type(back[key]) is type(value), (node.name, key)
                assert back[key] == value, (node.name, key)
