"""The parameter schema: every configuration value, declared once.

The same table validates ``config/*.yaml`` for the offline simulator and the LMI tool, and is what
the ROS nodes declare (type, description and range become a ``ParameterDescriptor``). The schema
carries no scenario values: those live in the YAML file only, so there is one source for them.

Names are the flattened ROS 2 parameter names (``master.arm.link_masses``); the YAML may nest them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from teleop_core.errors import ConfigError

__all__ = [
    'ANCHOR_MODES',
    'GAIN_PRESETS',
    'RECONSTRUCTION_MODES',
    'SCHEMA',
    'SIDES',
    'Kind',
    'ParamSpec',
    'ParamValue',
    'spec_for',
]

ParamValue = bool | int | float | str | list[float] | list[int] | list[str]

SIDES = ('master', 'slave')
GAIN_PRESETS = ('low', 'baseline', 'high')
ANCHOR_MODES = ('common', 'own', 'origin')
RECONSTRUCTION_MODES = ('zoh', 'extrapolate', 'interpolate', 'filter1', 'filter2')
"""How a receiver fills the controller steps between remote samples, in kernel-code order
(:mod:`teleop_core.reconstruction`)."""


class Kind(StrEnum):
    """Parameter types, named as ROS 2 names them."""

    DOUBLE = 'double'
    INTEGER = 'integer'
    STRING = 'string'
    DOUBLE_ARRAY = 'double_array'
    STRING_ARRAY = 'string_array'


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    ``low``/``high`` are inclusive bounds unless ``low_open``/``high_open`` say otherwise;
    ``length`` fixes the length of an array (``None``: any length of at least ``min_length``);
    ``choices`` restricts a string.
    """

    name: str
    kind: Kind
    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    length: int | None = None
    min_length: int = 0
    choices: tuple[str, ...] = ()

    def bounds_text(self) -> str:
        """Human-readable range, e.g. ``(0, 10000]``."""
        lo = '-inf' if self.low is None else f'{self.low:g}'
        hi = 'inf' if self.high is None else f'{self.high:g}'
        return f"{'(' if self.low_open or self.low is None else '['}{lo}, {hi}" \
            f"{')' if self.high_open or self.high is None else ']'}"

    def check(self, value: object) -> ParamValue:
        """Return ``value`` converted to this parameter's type, or raise :class:`ConfigError`.

        :raises ConfigError: wrong type, wrong length, not finite, out of range or not a choice;
            the message names the parameter, the bound and the value.
        """
        if self.kind is Kind.STRING:
            if not isinstance(value, str):
                raise ConfigError(f"parameter '{self.name}' must be a string, got {value!r}")
            if self.choices and value not in self.choices:
                raise ConfigError(
                    f"parameter '{self.name}' = {value!r} is not one of {', '.join(self.choices)}")
            return value
        if self.kind is Kind.STRING_ARRAY:
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise ConfigError(f"parameter '{self.name}' must be a list of strings, "
                                  f'got {value!r}')
            self._check_length(value)
            return list(value)
        if self.kind is Kind.INTEGER:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"parameter '{self.name}' must be an integer, got {value!r}")
            self._check_range(float(value), value)
            return value
        if self.kind is Kind.DOUBLE:
            x = self._to_float(value, self.name)
            self._check_range(x, value)
            return x
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"parameter '{self.name}' must be a list of numbers, got {value!r}")
        self._check_length(value)
        out = []
        for i, item in enumerate(value):
            x = self._to_float(item, f'{self.name}[{i}]')
            self._check_range(x, item, f'{self.name}[{i}]')
            out.append(x)
        return out

    def _check_length(self, value: list[object] | tuple[object, ...]) -> None:
        if self.length is not None and len(value) != self.length:
            raise ConfigError(
                f"parameter '{self.name}' must have exactly {self.length} elements, "
                f'got {len(value)}: {list(value)!r}')
        if len(value) < self.min_length:
            raise ConfigError(
                f"parameter '{self.name}' must have at least {self.min_length} elements, "
                f'got {len(value)}')

    @staticmethod
    def _to_float(value: object, name: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"parameter '{name}' must be a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise ConfigError(f"parameter '{name}' must be finite, got {value!r}")
        return x

    def _check_range(self, x: float, raw: object, name: str | None = None) -> None:
        name = name or self.name
        if self.low is not None:
            if self.low_open and not x > self.low:
                raise ConfigError(f"parameter '{name}' = {raw!r} is out of range: "
                                  f'must be > {self.low:g} (range {self.bounds_text()})')
            if not self.low_open and x < self.low:
                raise ConfigError(f"parameter '{name}' = {raw!r} is out of range: "
                                  f'must be >= {self.low:g} (range {self.bounds_text()})')
        if self.high is not None:
            if self.high_open and not x < self.high:
                raise ConfigError(f"parameter '{name}' = {raw!r} is out of range: "
                                  f'must be < {self.high:g} (range {self.bounds_text()})')
            if not self.high_open and x > self.high:
                raise ConfigError(f"parameter '{name}' = {raw!r} is out of range: "
                                  f'must be <= {self.high:g} (range {self.bounds_text()})')


# Long on purpose: the parameter table itself, data with one entry per parameter (not logic).
def _shared() -> list[ParamSpec]:
    d, i, s, a = Kind.DOUBLE, Kind.INTEGER, Kind.STRING, Kind.DOUBLE_ARRAY
    specs = [
        ParamSpec('gains', s, 'gain preset of tab:gainsets selecting k and a for both sides',
                  choices=GAIN_PRESETS),
    ]
    for preset in GAIN_PRESETS:
        specs += [
            ParamSpec(f'gain_presets.{preset}.k', d,
                      f'sliding feedback gain k_m = k_s of preset {preset} (eq:control)',
                      'N m s/rad', low=0.0, low_open=True, high=1e5),
            ParamSpec(f'gain_presets.{preset}.a', d,
                      f'design constant a_m = a_s of preset {preset} (eq:control)',
                      '', low=0.0, low_open=True, high=1e4),
        ]
    specs += [
        ParamSpec('controller.sliding_lambda', d, 'sliding surface slope, Lambda_i = value * I '
                  '(eq:slide)', '1/s', low=0.0, low_open=True, high=1e4),
        ParamSpec('controller.lambda', d, 'adaptation gain lambda_i of the weight-norm estimate '
                  '(eq:adapt-theta)', '', low=0.0, low_open=True, high=1e6),
        ParamSpec('controller.gamma', d, 'adaptation gain gamma_i of the uncertainty-bound '
                  'estimate (eq:adapt-d)', '', low=0.0, low_open=True, high=1e6),
        ParamSpec('controller.psi', d, 'sigma-modification leakage psi_i of theta_hat '
                  '(eq:adapt-theta)', '1/s', low=0.0, low_open=True, high=1e4),
        ParamSpec('controller.upsilon', d, 'sigma-modification leakage upsilon_i of d_hat '
                  '(eq:adapt-d)', '1/s', low=0.0, low_open=True, high=1e4),
        ParamSpec('controller.torque_limit', d, 'actuator limit per joint; the control law is '
                  'saturated to +-value after eq:control', 'N m', low=0.0, low_open=True,
                  high=1e6),
        ParamSpec('controller.theta_hat0', d, 'initial weight-norm estimate theta_hat(0)', '',
                  low=0.0, high=1e9),
        ParamSpec('controller.d_hat0', d, 'initial uncertainty-bound estimate d_hat(0)', 'N m',
                  low=0.0, high=1e9),
        ParamSpec('controller.theta_hat_max', d, 'upper bound of the weight-norm estimate: '
                  'theta_hat is projected onto [0, value] after each update (eq:adapt-theta, '
                  'docs/safety.md)', '', low=0.0, low_open=True, high=1e9),
        ParamSpec('controller.d_hat_max', d, 'upper bound of the uncertainty-bound estimate: '
                  'd_hat is projected onto [0, value] after each update (eq:adapt-d, '
                  'docs/safety.md)', 'N m', low=0.0, low_open=True, high=1e9),
        ParamSpec('controller.accel_filter_tau', d, 'time constant of the first-order filter on '
                  'the remote acceleration, estimated from the delayed velocity stream; 0 = raw '
                  'difference', 's', low=0.0, high=10.0),
        ParamSpec('rbf.nodes', i, 'number of Gaussian RBF nodes l', '', low=1, high=100000),
        ParamSpec('rbf.center_min', d, 'lowest RBF centre c_1 (all components of a centre are '
                  'equal)', '', low=-1e6, high=1e6),
        ParamSpec('rbf.center_max', d, 'highest RBF centre c_l', '', low=-1e6, high=1e6),
        ParamSpec('rbf.width', d, 'Gaussian width eta_j (same for every node)', '', low=0.0,
                  low_open=True, high=1e6),
        ParamSpec('channel.forward_delay', d, 'forward delay T_m, master to slave', 's',
                  low=0.0, high=60.0),
        ParamSpec('channel.backward_delay', d, 'backward delay T_s, slave to master', 's',
                  low=0.0, high=60.0),
        *_impairment_specs(),
        ParamSpec('timing.dt', d, 'fixed step of the arm integrator and of the controller',
                  's', low=1e-6, high=0.1),
        ParamSpec('timing.publish_rate', d, 'rate at which each side publishes its joint state '
                  '(the samples the channel delays); 1 / (rate * dt) must be an integer', 'Hz',
                  low=0.0, low_open=True, high=1e6),
        ParamSpec('timing.reconstruction', s, "how the receiver fills the controller steps "
                  "between two remote samples: 'interpolate' (the line between the last two "
                  'samples; the channel delivers each sample one sample period early, so the '
                  "controller sees the remote signal exactly the configured delay late), 'zoh' "
                  "(hold the newest sample; a torque spike at every sample for stiff gains), "
                  "'extrapolate', 'filter1' and 'filter2' (for comparison, docs/sampled_link.md)",
                  choices=RECONSTRUCTION_MODES),
        ParamSpec('timing.reconstruction_tau', d, "time constant of each low-pass stage of "
                  "'filter1' and 'filter2' (unused by the other modes)", 's', low=0.0,
                  high=1.0),
        ParamSpec('scenario.duration', d, 'length of the run', 's', low=0.0, low_open=True,
                  high=1e6),
        ParamSpec('scenario.anchor', s, "spring anchor of both impedances: 'common' (the slave's "
                  "initial end-effector position, for both arms), 'own' (each arm's own initial "
                  "end-effector position) or 'origin' (the literal G + J^T K H)",
                  choices=ANCHOR_MODES),
        ParamSpec('scenario.gravity', d, 'gravity acceleration, acting along -y in the arm '
                  'plane', 'm/s^2', low=0.0, high=100.0),
        ParamSpec('operator.switch_times', a, 'times at which the operator force changes, '
                  'strictly increasing', 's', low=0.0, high=1e6),
        ParamSpec('operator.forces', a, 'operator force f_h* along task-space x on the master: '
                  'value before the first switch time, then after each switch (one more than '
                  'switch_times)', 'N', low=-1e5, high=1e5, min_length=1),
        ParamSpec('environment.force', a, 'exogenous environment force f_e* on the slave, '
                  'task-space [x, y]', 'N', low=-1e5, high=1e5, length=2),
        ParamSpec('safety.position_min', a, 'lowest plausible joint angle of an incoming sample '
                  '(remote state or driver measurement), per joint', 'rad', low=-1e3, high=1e3,
                  length=2),
        ParamSpec('safety.position_max', a, 'highest plausible joint angle of an incoming '
                  'sample, per joint', 'rad', low=-1e3, high=1e3, length=2),
        ParamSpec('safety.velocity_limit', d, 'largest plausible |joint velocity| of an incoming '
                  'sample', 'rad/s', low=0.0, low_open=True, high=1e4),
        ParamSpec('safety.force_limit', d, 'largest plausible magnitude of an operator force '
                  'sample', 'N', low=0.0, low_open=True, high=1e6),
        ParamSpec('safety.future_tolerance', d, 'a sample stamped later than the receiver\'s '
                  'clock by more than this is refused', 's', low=0.0, high=10.0),
        ParamSpec('safety.remote_timeout', d, 'how much older than the configured delay the '
                  'newest remote sample may get before the side holds; an arriving sample older '
                  'than delay + this is stale and dropped', 's', low=0.0, low_open=True, high=10.0),
        ParamSpec('safety.state_timeout', d, 'driver mode: with no fresh local joint state for '
                  'this long the command is zero effort and the side holds', 's', low=0.0,
                  low_open=True, high=10.0),
        ParamSpec('safety.hold_damping', d, 'joint damping of the hold mode, which brings the arm '
                  'to rest while the link is lost', 'N m s/rad', low=0.0, high=1e4),
        ParamSpec('safety.ramp_time', d, 'ramp of the torque into and out of the hold mode', 's',
                  low=0.0, high=10.0),
        ParamSpec('lmi.min_decay_rate', d, 'smallest guaranteed decay rate alpha for which the '
                  'configured delays count as certified', '1/s', low=0.0, low_open=True,
                  high=1e3),
        # The driver's rate is timing.publish_rate: in driver mode the driver's joint_states are
        # the samples the channel delays (docs/stability.md, section 10).
        ParamSpec('driver.latency', d, 'driver mode: latency the certificate assumes from a '
                  'joint-state measurement to the moment the effort computed from it acts (DDS '
                  'transit and the driver\'s own latency not covered by the side\'s prediction; '
                  'arm_sim adds its command_latency to it)', 's', low=0.0, high=1.0),
    ]
    for side in SIDES:
        operator = 'operator' if side == 'master' else 'environment'
        specs += [
            ParamSpec(f'{side}.arm.link_masses', a, f'{side} point masses [m1, m2] at the link '
                      'ends', 'kg', low=0.0, low_open=True, high=1e4, length=2),
            ParamSpec(f'{side}.arm.link_lengths', a, f'{side} link lengths [l1, l2]', 'm',
                      low=0.0, low_open=True, high=100.0, length=2),
            ParamSpec(f'{side}.impedance.mass', d, f'{operator} mass M_k folded into the {side} '
                      'arm (eq:finaldyn)', 'kg', low=0.0, high=1e4),
            ParamSpec(f'{side}.impedance.damping', d, f'{operator} damping B_k', 'N s/m',
                      low=0.0, high=1e6),
            ParamSpec(f'{side}.impedance.stiffness', d, f'{operator} stiffness K_k', 'N/m',
                      low=0.0, high=1e7),
            ParamSpec(f'{side}.friction.viscous', a, f'{side} viscous friction [f_d1, f_d2] '
                      '(f_c = f_d qdot + k sin q)', 'N m s/rad', low=0.0, high=1e5, length=2),
            ParamSpec(f'{side}.friction.coulomb', a, f'{side} coefficients [k1, k2] of the '
                      'k sin(q) friction term the paper calls Coulomb', 'N m', low=0.0,
                      high=1e5, length=2),
            ParamSpec(f'{side}.disturbance.gain', d, f'{side} disturbance f = gain * '
                      '[q1 q1dot sin t, q2 q2dot sin t]', '', low=0.0, high=1e4),
            ParamSpec(f'{side}.initial.position', a, f'{side} initial joint angles, from the '
                      'horizontal', 'rad', low=-100.0, high=100.0, length=2),
            ParamSpec(f'{side}.initial.velocity', a, f'{side} initial joint velocities',
                      'rad/s', low=-1e3, high=1e3, length=2),
        ]
    return specs


def _impairment_specs() -> list[ParamSpec]:
    """``channel.impairment.*``: seeded jitter, loss, reordering and delay profile (off: 0s)."""
    d, i, s, a = Kind.DOUBLE, Kind.INTEGER, Kind.STRING, Kind.DOUBLE_ARRAY
    pre = 'channel.impairment.'
    return [
        ParamSpec(pre + 'seed', i, 'seed of every impairment draw; with the line and the '
                  "sample's index it fixes each sample's fate (teleop_core.impairments)", '',
                  low=0, high=2**31 - 1),
        ParamSpec(pre + 'jitter.distribution', s, 'distribution of the zero-mean delay jitter: '
                  "'uniform' on [-bound, bound] or 'normal' (sigma) truncated to it",
                  choices=('uniform', 'normal')),
        ParamSpec(pre + 'jitter.bound', d, 'largest |jitter| added to a sample\'s delay; 0 = no '
                  'jitter (the delay is clipped at 0)', 's', low=0.0, high=1.0),
        ParamSpec(pre + 'jitter.sigma', d, "standard deviation of the 'normal' jitter before "
                  'truncation', 's', low=0.0, low_open=True, high=1.0),
        ParamSpec(pre + 'loss.p_good_bad', d, 'Gilbert-Elliott loss: probability per sample of '
                  'moving from the good to the bad state (0: independent loss)', '', low=0.0,
                  high=1.0),
        ParamSpec(pre + 'loss.p_bad_good', d, 'Gilbert-Elliott loss: probability per sample of '
                  'moving from the bad back to the good state (1 / mean burst length)', '',
                  low=0.0, low_open=True, high=1.0),
        ParamSpec(pre + 'loss.good', d, 'probability that a sample is lost in the good state '
                  '(the independent loss rate)', '', low=0.0, high=1.0),
        ParamSpec(pre + 'loss.bad', d, 'probability that a sample is lost in the bad state', '',
                  low=0.0, high=1.0),
        ParamSpec(pre + 'reorder', i, '1 = each sample leaves at its own due time (the receiver '
                  'drops one overtaken by a later sample); 0 = never before the one ahead', '',
                  low=0, high=1),
        ParamSpec(pre + 'profile.times', a, 'scenario times of the delay profile, strictly '
                  'increasing; the offset is interpolated linearly between them and held '
                  'outside', 's', low=0.0, high=1e6, min_length=1),
        ParamSpec(pre + 'profile.offsets', a, 'delay added to the base delay of both lines at '
                  "each of 'profile.times' ([0.0]: none)", 's', low=-60.0, high=60.0,
                  min_length=1),
        ParamSpec(pre + 'profile.file', s, "delay trace replacing 'profile.times'/'offsets': "
                  "rows 'time_s, offset_s', checked at load ('': none)"),
    ]


SCHEMA: dict[str, ParamSpec] = {p.name: p for p in _shared()}


def spec_for(name: str) -> ParamSpec:
    """Return the spec of parameter ``name``.

    :raises ConfigError: the name is not declared; the message lists the closest names.
    """
    try:
        return SCHEMA[name]
    except KeyError:
        import difflib
        close = difflib.get_close_matches(name, SCHEMA, n=3)
        hint = f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ''
        raise ConfigError(f"unknown parameter '{name}'{hint}") from None
