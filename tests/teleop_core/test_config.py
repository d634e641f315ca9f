"""Loading and validating config/*.yaml."""

from __future__ import annotations

import math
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
    load_sections,
    parse_override,
    parse_yaml,
    ros_scalar,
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
    c = config.with_overrides(**{'channel.forward_delay': 0.0, 'controller.theta_hat0': 0.0,
                                 'timing.reconstruction': 'zoh'})
    assert c.forward_delay == 0.0


def test_interpolation_needs_a_delay_of_one_sample_period(config: TeleopConfig) -> None:
    """Both sides of the bound: one period (1 ms at 1 kHz) passes, just below is refused."""
    c = config.with_overrides(**{'channel.forward_delay': 0.001})
    assert c.line_delay_to('slave') == 0.0
    assert c.line_delay_to('master') == pytest.approx(c.backward_delay - 0.001)
    with pytest.raises(ConfigError, match=r"'channel.backward_delay' = 0.0009 s is shorter than "
                                          r"one sample period .* 'zoh' below one period"):
        config.with_overrides(**{'channel.backward_delay': 0.0009})
    zoh = config.with_overrides(**{'timing.reconstruction': 'zoh'})
    assert zoh.line_delay_to('slave') == zoh.forward_delay  # no lead without interpolation


def test_a_filter_reconstruction_needs_a_time_constant(config: TeleopConfig) -> None:
    with pytest.raises(ConfigError, match=r"'timing.reconstruction_tau' = 0 s must be > 0 with "
                                          r"'timing.reconstruction' = 'filter1'"):
        config.with_overrides(**{'timing.reconstruction': 'filter1'})
    c = config.with_overrides(**{'timing.reconstruction': 'filter1',
                                 'timing.reconstruction_tau': 0.002})
    assert c.reconstruction_lead == 0.0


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
    shared['channel.forward_delay'] = shared['channel'].pop('forward_delay')
    shared['channel.backward_delay'] = shared['channel'].pop('backward_delay')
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


@pytest.mark.parametrize(('text', 'value'), [
    # bool words, in their three spellings
    ('true', True), ('True', True), ('TRUE', True), ('yes', True), ('on', True), ('Y', True),
    ('y', True), ('false', False), ('No', False), ('OFF', False), ('n', False), ('N', False),
    # strtol(value, 0): decimal, hex, octal, signs
    ('0', 0), ('42', 42), ('-7', -7), ('+5', 5), ('0x1F', 31), ('-0x10', -16), ('010', 8),
    ('9223372036854775807', 2**63 - 1),
    # strtod: what strtol leaves or refuses
    ('1e-1', 0.1), ('1e5', 1e5), ('.5', 0.5), ('1.', 1.0), ('-2.5E+3', -2500.0), ('08', 8.0),
    ('9223372036854775808', 2.0**63), ('0x1p3', 8.0), ('inf', math.inf), ('-Infinity', -math.inf),
    ('.inf', math.inf), ('+.Inf', math.inf), ('-.inf', -math.inf),
    # else a string: YAML 1.1 words that ROS does not know, and out-of-range numbers
    ('null', 'null'), ('~', '~'), ('abc', 'abc'), ('1_000', '1_000'), ('1e', '1e'), ('.', '.'),
    ('1e400', '1e400'), ('1e-400', '1e-400'), ('0x', '0x'), ('yEs', 'yEs'),
])
def test_unquoted_scalars_read_as_ros_reads_them(text: str, value: object) -> None:
    got = ros_scalar(text)
    assert got == value
    assert type(got) is type(value)


@pytest.mark.parametrize('text', ['nan', 'NaN', '.nan', '.NAN', '-nan'])
def test_nan_spellings_are_doubles(text: str) -> None:
    got = ros_scalar(text)
    assert isinstance(got, float)
    assert math.isnan(got)


def test_quoted_scalars_are_strings_and_keys_stay_strings() -> None:
    doc = parse_yaml("a: '1e5'\nb: \"true\"\nc: 1e5\ny: 1\nd: [1e-1, '2', 0x10]\n", 'test')
    assert doc == {'a': '1e5', 'b': 'true', 'c': 1e5, 'y': 1, 'd': [0.1, '2', 16]}


def test_exponent_numbers_in_a_file_are_numbers(tmp_path: Path) -> None:
    """1e-1 and 1e5 in the file are doubles (PyYAML alone reads them as strings)."""
    text = DEFAULT_CONFIG.read_text()
    text = text.replace('forward_delay: 0.1 ', 'forward_delay: 1e-1 ')
    text = text.replace('stiffness: 1000.0', 'stiffness: 1e3')
    path = tmp_path / 'exp.yaml'
    path.write_text(text)
    c = load_config(path)
    assert c.forward_delay == 0.1
    assert c.master.impedance.stiffness == 1000.0
    assert parse_override('operator.forces=[0, 1e1, -5e0]')[1] == [0, 10.0, -5.0]


def test_non_finite_numbers_are_read_then_refused_by_the_schema(config: TeleopConfig) -> None:
    for text in ('.inf', 'nan', '-inf'):
        name, value = parse_override(f'controller.torque_limit={text}')
        with pytest.raises(ConfigError, match=r"'controller\.torque_limit' must be finite"):
            config.with_overrides(**{name: value})


def test_a_quoted_number_is_refused_as_a_string(config: TeleopConfig) -> None:
    name, value = parse_override("channel.forward_delay='0.1'")
    with pytest.raises(ConfigError, match=r"must be a number, got '0\.1'"):
        config.with_overrides(**{name: value})


@pytest.mark.parametrize('data', [b'\x89PNG\r\n\x1a\n\xff\xfe\x00', b'gains: \xe9t\xe9\n'])
def test_a_binary_file_is_one_clear_error(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / 'binary.yaml'
    path.write_bytes(data)
    with pytest.raises(ConfigError, match=r'is not a text \(UTF-8\) file: byte 0x'):
        load_config(path)


def test_control_characters_are_not_valid_yaml(tmp_path: Path) -> None:
    path = tmp_path / 'nul.yaml'
    path.write_bytes(b'/**:\n  ros__parameters:\n    gains: \x00\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_config(path)


def test_every_section_is_read_with_the_same_rules() -> None:
    sections = load_sections(DEFAULT_CONFIG)
    assert set(sections) >= {'/**', '/master', '/slave', '/channel', '/recorder', '/operator'}
    assert sections['/master']['loop_rate'] == 250.0
    assert sections['/master']['qos.depth'] == 1000
    assert sections['/**'] == load_parameters(DEFAULT_CONFIG)


def test_projection_bounds_hold_the_initial_estimates(config: TeleopConfig) -> None:
    ok = config.with_overrides(**{'controller.d_hat0': config.controller.d_hat_max})
    assert ok.controller.d_hat0 == ok.controller.d_hat_max
    with pytest.raises(ConfigError, match=r"'controller.theta_hat0' = 11 must not exceed"):
        config.with_overrides(**{'controller.theta_hat0': 11.0})
