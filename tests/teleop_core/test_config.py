"""Loading and validating config/*.yaml."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from teleop_core.config import (
    Side,
    TeleopConfig,
    build_config,
    load_config,
    load_parameters,
    parse_override,
)
from teleop_core.errors import ConfigError
from teleop_core.schema import SCHEMA

from ..conftest import DEFAULT_CONFIG


def test_default_file_holds_the_paper_values(config: TeleopConfig) -> None:
    assert config.gains == 'baseline'
    assert (config.controller.k, config.controller.a) == (100.0, 5.0)
    assert config.forward_delay == config.backward_delay == 0.1
    assert config.master.arm.m1 == 1.5
    assert config.slave.viscous == (3.0, 3.0)
    assert config.slave.coulomb == (4.0, 6.0)
    np.testing.assert_allclose(config.master.q0, [0.4 * np.pi, 0.2 * np.pi])
    np.testing.assert_allclose(config.slave.q0, [0.25 * np.pi, 0.1 * np.pi])
    assert config.operator.force_at(3.99) == 0.0
    assert config.operator.force_at(4.0) == 5.0
    assert config.operator.force_at(22.0) == 0.0
    assert set(load_parameters(DEFAULT_CONFIG)) == set(SCHEMA)  # every declared key, no more


@pytest.mark.parametrize(('preset', 'k', 'a'), [('low', 30.0, 2.5), ('high', 300.0, 10.0)])
def test_gain_presets_selectable_without_editing(preset: str, k: float, a: float) -> None:
    c = load_config(DEFAULT_CONFIG, gains=preset)
    assert (c.controller.k, c.controller.a, c.gains) == (k, a, preset)


def test_anchor_modes(config: TeleopConfig) -> None:
    slave_ee = (0.6 * np.cos(0.25 * np.pi) + 0.4 * np.cos(0.35 * np.pi),
                0.6 * np.sin(0.25 * np.pi) + 0.4 * np.sin(0.35 * np.pi))
    np.testing.assert_allclose(config.master.anchor, slave_ee)
    np.testing.assert_allclose(config.slave.anchor, slave_ee)
    own = config.with_overrides(**{'scenario.anchor': 'own'})
    assert not np.allclose(own.master.anchor, own.slave.anchor)
    origin = config.with_overrides(**{'scenario.anchor': 'origin'})
    assert origin.side(Side.MASTER).anchor == (0.0, 0.0)


@pytest.mark.parametrize(('name', 'value', 'message'), [
    ('gain_presets.high.k', 0.0, r"'gain_presets.high.k' = 0.0 is out of range: must be > 0"),
    ('channel.forward_delay', -0.1, r"'channel.forward_delay' = -0.1 .* must be >= 0"),
    ('controller.torque_limit', float('nan'), 'must be finite'),
    ('master.arm.link_masses', [1.0], 'exactly 2 elements'),
    ('rbf.nodes', 2.5, 'must be an integer'),
    ('gains', 'medium', 'not one of low, baseline, high'),
    ('timing.publish_rate', 3000.0, 'whole number'),
    ('operator.forces', [0.0, 1.0], 'one element more'),
    ('operator.switch_times', [4.0, 3.0, 5.0, 6.0, 7.0, 8.0], 'strictly increasing'),
    ('rbf.center_max', -3.0, 'must be below'),
])
def test_bad_values_name_the_key_the_bound_and_the_value(config: TeleopConfig, name: str,
                                                          value: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        config.with_overrides(**{name: value})  # type: ignore[arg-type]


def test_values_at_the_bounds_pass(config: TeleopConfig) -> None:
    c = config.with_overrides(**{'channel.forward_delay': 0.0, 'controller.theta_hat0': 0.0})
    assert c.forward_delay == 0.0


def test_unknown_and_missing_keys(config: TeleopConfig) -> None:
    params = dict(config.parameters)
    params['controler.psi'] = 1.0
    with pytest.raises(ConfigError, match=r"unknown parameter 'controler\.psi'.*controller\.psi"):
        build_config(params)
    params = dict(config.parameters)
    del params['rbf.width']
    with pytest.raises(ConfigError, match=r'missing parameter\(s\): rbf.width'):
        build_config(params)


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match='cannot read'):
        load_config(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('a: [1, 2\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_config(bad)
    flat = tmp_path / 'flat.yaml'
    flat.write_text(yaml.safe_dump({'gains': 'low'}))
    with pytest.raises(ConfigError, match="'/\\*\\*' section"):
        load_config(flat)


def test_dotted_and_nested_keys_are_the_same(tmp_path: Path) -> None:
    doc = yaml.safe_load(DEFAULT_CONFIG.read_text())
    shared = doc['/**']['ros__parameters']
    shared['channel.forward_delay'] = shared.pop('channel')['forward_delay']
    shared['channel.backward_delay'] = 0.1
    path = tmp_path / 'dotted.yaml'
    path.write_text(yaml.safe_dump(doc))
    assert load_config(path).forward_delay == 0.1


def test_overrides_parse_yaml_values() -> None:
    assert parse_override('scenario.anchor=own') == ('scenario.anchor', 'own')
    assert parse_override('operator.forces=[0, 1]') == ('operator.forces', [0, 1])
    with pytest.raises(ConfigError, match='name=value'):
        parse_override('scenario.anchor')
    with pytest.raises(ConfigError, match='unknown parameter'):
        parse_override('nope=1')


def test_safety_position_window_must_be_ordered(config: TeleopConfig) -> None:
    """The plausible-angle window of each joint is non-empty; an inverted one is refused."""
    narrow = config.with_overrides(**{'safety.position_min': [-0.5, -0.5],
                                      'safety.position_max': [-0.4, 0.5]})
    assert narrow.safety.position_min == (-0.5, -0.5)
    assert narrow.safety.position_max == (-0.4, 0.5)
    with pytest.raises(ConfigError, match=r'joint 1 has \[0.5, 0.4\]'):
        config.with_overrides(**{'safety.position_min': [0.5, -0.5],
                                 'safety.position_max': [0.4, 0.5]})
