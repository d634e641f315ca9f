"""Loading and validating the scenario configuration (``config/*.yaml``).

The file is a ROS 2 parameter file. The values under ``/**`` are the scenario shared by every node
and tool; per-node sections (``/master``, ``/channel``, ...) hold node-only settings and are left to
the nodes. :func:`load_config` returns a :class:`TeleopConfig`, the typed view every pure module
works from.
"""

from __future__ import annotations

import itertools
import math
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from teleop_core.errors import ConfigError
from teleop_core.impairments import Impairment, impairment_from_params
from teleop_core.schema import GAIN_PRESETS, SCHEMA, ParamValue, spec_for

__all__ = [
    'ArmParams',
    'ControllerParams',
    'Impedance',
    'OperatorProfile',
    'RbfParams',
    'SafetyParams',
    'Side',
    'SideConfig',
    'TeleopConfig',
    'build_config',
    'flatten',
    'load_config',
    'load_parameters',
    'load_sections',
    'parse_override',
    'parse_yaml',
    'ros_scalar',
]

SHARED_SECTION = '/**'


class Side(StrEnum):
    """One side of the teleoperator."""

    MASTER = 'master'
    SLAVE = 'slave'

    @property
    def remote(self) -> Side:
        """The counterpart side."""
        return Side.SLAVE if self is Side.MASTER else Side.MASTER


@dataclass(frozen=True)
class ArmParams:
    """Geometry and masses of a 2R point-mass arm (masses at the link ends)."""

    m1: float
    m2: float
    l1: float
    l2: float
    gravity: float = 9.81


@dataclass(frozen=True)
class Impedance:
    """Mass-spring-damper of the operator (master) or environment (slave), task space."""

    mass: float
    damping: float
    stiffness: float


@dataclass(frozen=True)
class SideConfig:
    """Everything physical about one side: arm, folded impedance, friction, disturbance, start."""

    side: Side
    arm: ArmParams
    impedance: Impedance
    anchor: tuple[float, float]
    viscous: tuple[float, float]
    coulomb: tuple[float, float]
    disturbance_gain: float
    q0: tuple[float, float]
    qd0: tuple[float, float]
    external_force: tuple[float, float]
    """Constant task-space force on the end effector: 0 on the master, -f_e* on the slave."""


@dataclass(frozen=True)
class ControllerParams:
    """Gains of eq:control, eq:adapt-theta and eq:adapt-d for one side."""

    k: float
    a: float
    sliding_lambda: float
    lam: float
    gamma: float
    psi: float
    upsilon: float
    torque_limit: float
    theta_hat0: float
    d_hat0: float
    accel_filter_tau: float
    theta_hat_max: float
    d_hat_max: float


@dataclass(frozen=True)
class RbfParams:
    """Gaussian RBF network: ``nodes`` centres evenly spaced on [center_min, center_max]."""

    nodes: int
    center_min: float
    center_max: float
    width: float

    def centers(self) -> np.ndarray:
        """Scalar centres c_j (each centre vector has all components equal to c_j)."""
        return np.linspace(self.center_min, self.center_max, self.nodes)


@dataclass(frozen=True)
class OperatorProfile:
    """Piecewise-constant operator force along task-space x (docs/paper.md, scenario values)."""

    switch_times: tuple[float, ...]
    forces: tuple[float, ...]

    def force_at(self, t: float) -> float:
        """Force at time ``t``; right-continuous at the switch times."""
        idx = int(np.searchsorted(np.asarray(self.switch_times), t, side='right'))
        return self.forces[idx]


@dataclass(frozen=True)
class SafetyParams:
    """Plausibility bounds of incoming samples and the link-loss hold (``safety.*``)."""

    position_min: tuple[float, float]
    position_max: tuple[float, float]
    velocity_limit: float
    force_limit: float
    future_tolerance: float
    remote_timeout: float
    state_timeout: float
    hold_damping: float
    ramp_time: float


@dataclass(frozen=True)
class TeleopConfig:
    """The validated scenario: both sides, controller, RBF, channel, timing, operator."""

    master: SideConfig
    slave: SideConfig
    controller: ControllerParams
    rbf: RbfParams
    forward_delay: float
    backward_delay: float
    dt: float
    publish_rate: float
    reconstruction: str
    reconstruction_tau: float
    duration: float
    anchor_mode: str
    gains: str
    operator: OperatorProfile
    min_decay_rate: float
    safety: SafetyParams
    driver_latency: float
    """Actuation latency of the driver loop the certificate assumes, s (driver.latency)."""
    impairment: Impairment
    """Seeded jitter, loss, reordering, delay profile of the channel (``channel.impairment.*``)."""
    parameters: Mapping[str, ParamValue] = field(repr=False)
    """The flat, validated parameter values this configuration was built from."""
    source: str = '<memory>'

    def side(self, side: Side | str) -> SideConfig:
        """The configuration of ``side``."""
        return self.master if Side(side) is Side.MASTER else self.slave

    def delay_to(self, side: Side | str) -> float:
        """Delay T at which ``side``'s controller sees its counterpart (the certified one), s."""
        return self.backward_delay if Side(side) is Side.MASTER else self.forward_delay

    @property
    def reconstruction_lead(self) -> float:
        """How much earlier than T the channel delivers a sample, s.

        Interpolation reads the line between the last two samples one sample period late
        (docs/sampled_link.md); delivering each sample that period early keeps the delay the
        controller sees at T. The other modes are delivered at T.
        """
        return 1.0 / self.publish_rate if self.reconstruction == 'interpolate' else 0.0

    def line_delay_to(self, side: Side | str) -> float:
        """Base delay of the channel line feeding ``side``: T minus the lead, s.

        What the channel and the offline loop apply; the impairments' jitter and profile come on
        top of it.
        """
        return self.delay_to(side) - self.reconstruction_lead

    @property
    def publish_every(self) -> int:
        """Integration steps between two published samples."""
        return round(1.0 / (self.publish_rate * self.dt))

    @property
    def n_steps(self) -> int:
        """Integration steps of the whole run."""
        return round(self.duration / self.dt)

    def with_overrides(self, **values: ParamValue) -> TeleopConfig:
        """A new configuration with some flat parameters replaced (validated again)."""
        params = dict(self.parameters)
        params.update(values)
        return build_config(params, source=self.source)


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Flatten nested YAML mappings into dotted ROS 2 parameter names."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if not isinstance(key, str):
            raise ConfigError(f'parameter names must be strings, got {key!r} under {prefix!r}')
        name = f'{prefix}.{key}' if prefix else key
        if isinstance(value, Mapping):
            out.update(flatten(value, name))
        else:
            out[name] = value
    return out


# rcl_yaml_param_parser reads an unquoted scalar as a bool word, else strtol(value, 0), else
# strtod, else a string (its get_value); the patterns are those C functions' whole-string syntax.
_ROS_TRUE = frozenset({'Y', 'y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'})
_ROS_FALSE = frozenset({'N', 'n', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off',
                        'OFF'})
_STRTOL = re.compile(r'[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_STRTOD_DEC = re.compile(r'[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?')
_STRTOD_HEX = re.compile(
    r'[+-]?0[xX]([0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)([pP][+-]?[0-9]+)?')
_STRTOD_WORD = re.compile(r'[+-]?(inf|infinity|nan(\([0-9a-zA-Z_]*\))?)', re.IGNORECASE)
_YAML_SPECIAL = {'.nan': math.nan, '.NaN': math.nan, '.NAN': math.nan}
_YAML_SPECIAL.update({f'{sign}.{word}': (-math.inf if sign == '-' else math.inf)
                      for sign in ('', '+', '-') for word in ('inf', 'Inf', 'INF')})
_INT64 = (-2**63, 2**63 - 1)


def _strtod(value: str) -> float | None:
    if value in _YAML_SPECIAL:
        return _YAML_SPECIAL[value]
    if _STRTOD_WORD.fullmatch(value):
        x = math.nan if value.lstrip('+-').lower().startswith('nan') else math.inf
        return -x if value.startswith('-') else x
    dec, hexa = _STRTOD_DEC.fullmatch(value), _STRTOD_HEX.fullmatch(value)
    match = dec or hexa
    if match is None:
        return None
    try:
        x = float(value) if dec else float.fromhex(value)
    except OverflowError:
        return None
    # strtod sets ERANGE on overflow and on underflow; rcl then keeps the value as a string.
    underflow = abs(x) < sys.float_info.min and any(c not in '0.' for c in match.group(1))
    return None if math.isinf(x) or underflow else x


def ros_scalar(value: str) -> bool | int | float | str:
    """An unquoted YAML scalar read the way ROS 2's parameter-file parser reads it.

    Bool words (``true``/``yes``/``on``/``y`` and their false forms, in three spellings), then an
    integer as C ``strtol(value, 0)`` reads it (``0x1F`` is 31, ``010`` is 8), then a double as
    ``strtod`` reads it (``1e-1``, ``1e5``, ``.5``, ``inf``, ``nan``, ``.inf``, ``-.inf``,
    ``.nan``), else the string itself. Out-of-range numbers are strings, as in rcl.
    """
    if value in _ROS_TRUE:
        return True
    if value in _ROS_FALSE:
        return False
    if _STRTOL.fullmatch(value):
        digits = value.lstrip('+-')
        if digits[:2] in ('0x', '0X'):
            number = int(digits[2:], 16)
        else:
            number = int(digits, 8 if digits.startswith('0') else 10)
        number = -number if value.startswith('-') else number
        if _INT64[0] <= number <= _INT64[1]:
            return number
    x = _strtod(value)
    return value if x is None else x


def _from_node(node: yaml.Node, where: str) -> Any:
    # Plain scalars by the rcl rules; quoted and block scalars stay strings; keys are strings.
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for key, value in node.value:
            if not isinstance(key, yaml.ScalarNode):
                raise ConfigError(f'{where}: line {key.start_mark.line + 1}: parameter names '
                                  'must be plain strings')
            out[key.value] = _from_node(value, where)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_from_node(item, where) for item in node.value]
    assert isinstance(node, yaml.ScalarNode)
    if node.style is not None:
        return node.value
    if node.value == '':
        return None  # rcl: "No value"; the schema names the key
    return ros_scalar(node.value)


def parse_yaml(text: str, where: str) -> Any:
    """Parse YAML ``text`` with the scalar rules of ROS 2's parameter files (:func:`ros_scalar`).

    :raises ConfigError: not valid YAML; the message names ``where``.
    """
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        raise ConfigError(f'{where} is not valid YAML: {" ".join(str(exc).split())}') from exc
    return None if node is None else _from_node(node, where)


def _read_text(path: Path) -> str:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f'cannot read configuration {path}: {exc.strerror}') from exc
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise ConfigError(f'{path} is not a text (UTF-8) file: byte 0x{data[exc.start]:02x} at '
                          f'offset {exc.start} cannot be decoded') from None


def load_sections(path: str | Path) -> dict[str, dict[str, Any]]:
    """Every section of a ROS 2 parameter file, its ``ros__parameters`` flattened, unvalidated.

    Keys are the section names as written (``/**``, ``/master``, ...). Values are read with the
    scalar rules of ROS 2's own parser (:func:`ros_scalar`).

    :raises ConfigError: the file is missing, not UTF-8 text, not YAML, lacks a ``/**`` section,
        or a section lacks ``ros__parameters``.
    """
    path = Path(path)
    doc = parse_yaml(_read_text(path), str(path))
    if not isinstance(doc, Mapping) or SHARED_SECTION not in doc:
        raise ConfigError(f"{path} is not a ROS 2 parameter file with a '/**' section "
                          "(expected '/**:' then 'ros__parameters:')")
    out = {}
    for node, section in doc.items():
        if not isinstance(section, Mapping) or 'ros__parameters' not in section:
            raise ConfigError(f"{path}: section '{node}' must contain 'ros__parameters'")
        params = section['ros__parameters']
        if not isinstance(params, Mapping):
            raise ConfigError(f"{path}: '{node}: ros__parameters' must be a mapping")
        out[node] = flatten(params)
    return out


def load_parameters(path: str | Path) -> dict[str, Any]:
    """Read the ``/**`` section of a ROS 2 parameter file as flat, unvalidated values.

    :raises ConfigError: as :func:`load_sections`.
    """
    return load_sections(path)[SHARED_SECTION]


def parse_override(text: str) -> tuple[str, Any]:
    """Parse a command-line override ``name=value`` (the value read as in a parameter file).

    :raises ConfigError: no ``=``, or an unknown name.
    """
    name, sep, raw = text.partition('=')
    name = name.strip()
    if not sep or not name:
        raise ConfigError(f"override {text!r} must look like name=value, e.g. scenario.anchor=own")
    spec_for(name)
    return name, parse_yaml(raw, f'override {text!r}: value')


def load_config(path: str | Path, *, gains: str | None = None, duration: float | None = None,
                overrides: Mapping[str, Any] | None = None) -> TeleopConfig:
    """Load and validate a configuration file.

    :param path: ROS 2 parameter file (``config/teleop.yaml``).
    :param gains: gain preset replacing the file's ``gains`` (``low``, ``baseline``, ``high``).
    :param duration: run length replacing ``scenario.duration``.
    :param overrides: further flat parameter values replacing the file's.
    :raises ConfigError: unreadable file, unknown or missing key, or a value out of range.
    """
    params = load_parameters(path)
    if gains is not None:
        params['gains'] = gains
    if duration is not None:
        params['scenario.duration'] = duration
    if overrides:
        params.update(overrides)
    return build_config(params, source=str(path))


def _validate(raw: Mapping[str, Any]) -> dict[str, ParamValue]:
    for name in raw:
        spec_for(name)
    missing = sorted(set(SCHEMA) - set(raw))
    if missing:
        listed = ', '.join(missing[:6]) + (' ...' if len(missing) > 6 else '')
        raise ConfigError(f'missing parameter(s): {listed}; every declared parameter must be set '
                          '(see config/teleop.yaml for the full list)')
    return {name: SCHEMA[name].check(value) for name, value in raw.items()}


def _floats(value: ParamValue) -> list[float]:
    assert isinstance(value, list)
    return [float(v) for v in value]


def _pair(value: ParamValue) -> tuple[float, float]:
    v = _floats(value)
    return v[0], v[1]


def _forward_kinematics(arm: ArmParams, q: tuple[float, float]) -> tuple[float, float]:
    # Only used to place the spring anchor; the dynamics use teleop_core.arm.
    return (arm.l1 * math.cos(q[0]) + arm.l2 * math.cos(q[0] + q[1]),
            arm.l1 * math.sin(q[0]) + arm.l2 * math.sin(q[0] + q[1]))


def _side(p: Mapping[str, ParamValue], side: Side, anchor: tuple[float, float],
          external_force: tuple[float, float]) -> SideConfig:
    masses = _pair(p[f'{side.value}.arm.link_masses'])
    lengths = _pair(p[f'{side.value}.arm.link_lengths'])
    gravity = p['scenario.gravity']
    assert isinstance(gravity, float)
    imp = [p[f'{side.value}.impedance.{k}'] for k in ('mass', 'damping', 'stiffness')]
    dist = p[f'{side.value}.disturbance.gain']
    assert isinstance(dist, float)
    return SideConfig(
        side=side,
        arm=ArmParams(masses[0], masses[1], lengths[0], lengths[1], gravity),
        impedance=Impedance(*(float(x) for x in imp)),  # type: ignore[arg-type]
        anchor=anchor,
        viscous=_pair(p[f'{side.value}.friction.viscous']),
        coulomb=_pair(p[f'{side.value}.friction.coulomb']),
        disturbance_gain=dist,
        q0=_pair(p[f'{side.value}.initial.position']),
        qd0=_pair(p[f'{side.value}.initial.velocity']),
        external_force=external_force,
    )


def build_config(raw: Mapping[str, Any], *, source: str = '<memory>') -> TeleopConfig:
    """Validate flat parameter values and build the typed configuration.

    :raises ConfigError: unknown or missing key, value out of range, or inconsistent values
        (centre range, operator profile, step versus publish rate).
    """
    p = _validate(raw)
    f = {k: v for k, v in p.items() if isinstance(v, float)}
    _check_rbf_range(p, f)
    operator = _operator_profile(p)
    _check_timing(f['timing.dt'], f['timing.publish_rate'])
    reconstruction = _reconstruction(p, f)
    gains, anchor_mode = p['gains'], p['scenario.anchor']
    assert isinstance(gains, str)
    assert isinstance(anchor_mode, str)
    master, slave = _sides(p, anchor_mode)
    return TeleopConfig(
        master=master, slave=slave, controller=_controller(f, gains), rbf=_rbf(p, f),
        forward_delay=f['channel.forward_delay'], backward_delay=f['channel.backward_delay'],
        dt=f['timing.dt'], publish_rate=f['timing.publish_rate'], reconstruction=reconstruction,
        reconstruction_tau=f['timing.reconstruction_tau'], duration=f['scenario.duration'],
        anchor_mode=anchor_mode, gains=gains,
        operator=operator, min_decay_rate=f['lmi.min_decay_rate'], safety=_safety(p, f),
        driver_latency=f['driver.latency'], impairment=impairment_from_params(p), parameters=p,
        source=source)


def _safety(p: Mapping[str, ParamValue], f: Mapping[str, float]) -> SafetyParams:
    lo, hi = _pair(p['safety.position_min']), _pair(p['safety.position_max'])
    for joint in range(2):
        if not lo[joint] < hi[joint]:
            raise ConfigError(
                f"parameter 'safety.position_min' must be below 'safety.position_max' for every "
                f'joint: joint {joint + 1} has [{lo[joint]:g}, {hi[joint]:g}]')
    return SafetyParams(
        position_min=lo, position_max=hi, velocity_limit=f['safety.velocity_limit'],
        force_limit=f['safety.force_limit'], future_tolerance=f['safety.future_tolerance'],
        remote_timeout=f['safety.remote_timeout'], state_timeout=f['safety.state_timeout'],
        hold_damping=f['safety.hold_damping'], ramp_time=f['safety.ramp_time'])


def _reconstruction(p: Mapping[str, ParamValue], f: Mapping[str, float]) -> str:
    mode, tau = p['timing.reconstruction'], f['timing.reconstruction_tau']
    assert isinstance(mode, str)
    if mode.startswith('filter') and not tau > 0.0:
        raise ConfigError(f"parameter 'timing.reconstruction_tau' = {tau:g} s must be > 0 with "
                          f"'timing.reconstruction' = {mode!r}")
    if mode == 'interpolate':
        # The channel delivers one period early (TeleopConfig.reconstruction_lead).
        period = 1.0 / f['timing.publish_rate']
        for key in ('channel.forward_delay', 'channel.backward_delay'):
            if f[key] < period - 1e-12:
                raise ConfigError(
                    f"parameter '{key}' = {f[key]:g} s is shorter than one sample period "
                    f"(1 / 'timing.publish_rate' = {period:g} s), which "
                    "'timing.reconstruction' = 'interpolate' needs; use 'zoh' below one period")
    return mode


def _check_rbf_range(p: Mapping[str, ParamValue], f: Mapping[str, float]) -> None:
    # A single node sits at center_min; only a spread of nodes needs an ordered range.
    if not f['rbf.center_min'] < f['rbf.center_max'] and p['rbf.nodes'] != 1:
        raise ConfigError(f"parameter 'rbf.center_min' = {f['rbf.center_min']:g} must be below "
                          f"'rbf.center_max' = {f['rbf.center_max']:g}")


def _operator_profile(p: Mapping[str, ParamValue]) -> OperatorProfile:
    times = _floats(p['operator.switch_times'])
    forces = _floats(p['operator.forces'])
    if any(b <= a for a, b in itertools.pairwise(times)):
        raise ConfigError(f"parameter 'operator.switch_times' must be strictly increasing, "
                          f'got {times}')
    if len(forces) != len(times) + 1:
        raise ConfigError(f"parameter 'operator.forces' must have one element more than "
                          f"'operator.switch_times' ({len(times) + 1}), got {len(forces)}")
    return OperatorProfile(tuple(times), tuple(forces))


def _check_timing(dt: float, rate: float) -> None:
    # A sample every whole number of steps, and a step the nanosecond clocks hold exactly.
    ratio = 1.0 / (rate * dt)
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
        raise ConfigError(f"parameter 'timing.publish_rate' = {rate:g} Hz with 'timing.dt' = "
                          f'{dt:g} s gives {ratio:g} steps per sample; it must be a whole number '
                          '>= 1 (pick a rate that divides 1/dt)')
    if abs(dt * 1e9 - round(dt * 1e9)) > 1e-3:
        raise ConfigError(f"parameter 'timing.dt' = {dt!r} must be a whole number of nanoseconds")


def _controller(f: Mapping[str, float], gains: str) -> ControllerParams:
    assert gains in GAIN_PRESETS
    for est in ('theta_hat', 'd_hat'):
        if f[f'controller.{est}0'] > f[f'controller.{est}_max']:
            raise ConfigError(
                f"parameter 'controller.{est}0' = {f[f'controller.{est}0']:g} must not exceed "
                f"'controller.{est}_max' = {f[f'controller.{est}_max']:g}")
    return ControllerParams(
        k=f[f'gain_presets.{gains}.k'], a=f[f'gain_presets.{gains}.a'],
        sliding_lambda=f['controller.sliding_lambda'], lam=f['controller.lambda'],
        gamma=f['controller.gamma'], psi=f['controller.psi'], upsilon=f['controller.upsilon'],
        torque_limit=f['controller.torque_limit'], theta_hat0=f['controller.theta_hat0'],
        d_hat0=f['controller.d_hat0'], accel_filter_tau=f['controller.accel_filter_tau'],
        theta_hat_max=f['controller.theta_hat_max'], d_hat_max=f['controller.d_hat_max'])


def _rbf(p: Mapping[str, ParamValue], f: Mapping[str, float]) -> RbfParams:
    nodes = p['rbf.nodes']
    assert isinstance(nodes, int)
    return RbfParams(nodes, f['rbf.center_min'], f['rbf.center_max'], f['rbf.width'])


def _sides(p: Mapping[str, ParamValue], anchor_mode: str) -> tuple[SideConfig, SideConfig]:
    """Both sides, with the spring anchors placed by ``scenario.anchor``.

    'common': both at the slave's initial end-effector position; 'own': each arm's own;
    'origin': (0, 0). The slave carries the environment force as -f_e*.
    """
    # Built once without the anchor to get geometry and start, then the anchor is placed.
    sides = {side: _side(p, side, (0.0, 0.0), (0.0, 0.0)) for side in Side}
    own = {s: _forward_kinematics(c.arm, c.q0) for s, c in sides.items()}
    anchors = {
        'common': dict.fromkeys(Side, own[Side.SLAVE]),
        'own': own,
        'origin': dict.fromkeys(Side, (0.0, 0.0)),
    }[anchor_mode]
    env_force = _pair(p['environment.force'])
    master = replace(sides[Side.MASTER], anchor=anchors[Side.MASTER])
    slave = replace(sides[Side.SLAVE], anchor=anchors[Side.SLAVE],
                    external_force=(-env_force[0], -env_force[1]))
    return master, slave
