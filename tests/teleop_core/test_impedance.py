"""The impedance command: the controller's feedback law evaluated by the driver."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleop_core.config import Side, TeleopConfig
from teleop_core.controller import O_SIG2, O_TAU, O_TAU_RAW, S_Q, S_QD, side_control
from teleop_core.impedance import (
    COMMAND_FIELDS,
    COMMAND_SIZE,
    I_D,
    I_EPS,
    I_GAIN,
    I_LAMBDA,
    I_QDREF,
    I_QREF,
    check_command,
    command_from_controller,
    impedance_torque,
)
from teleop_core.plausibility import Reason
from teleop_core.stepper import ArmStepper, SideStepper


def _tracked(config: TeleopConfig, steps: int = 400) -> SideStepper:
    """A master stepper some steps into the run, with a remote sample and non-zero estimates."""
    st = SideStepper(config, Side.MASTER, builtin_operator=False)
    st.receive(0, config.slave.q0, (0.3, -0.2))
    st.advance(steps)
    st.receive(st.t_ns, (0.9, 0.2), (0.1, 0.05))
    return st


@pytest.mark.parametrize(('q', 'qd'), [((1.0, 0.5), (0.0, 0.1)),       # within the limit
                                       ((3.0, -2.0), (9.0, -9.0)),     # saturated, both signs
                                       ((-1.0, 2.0), (-9.0, 9.0))])
def test_driver_law_is_the_controllers_law(config: TeleopConfig, q: tuple[float, float],
                                           qd: tuple[float, float]) -> None:
    """On the state a controller period sees, the driver's torque is the controller's."""
    st = _tracked(config)
    before = st.state.copy()
    before[S_Q:S_Q + 2], before[S_QD:S_QD + 2] = q, qd
    s, out = before.copy(), np.zeros_like(st.out)
    side_control(st.controller.vector, st.controller.centers, s, st.t, config.dt, out)
    cmd = np.array(command_from_controller(st.controller.vector, before, out, st.t))
    tau = np.zeros(2)
    assert impedance_torque(cmd, np.array([*q, *qd]), config.controller.torque_limit, tau)
    np.testing.assert_allclose(tau, out[O_TAU:O_TAU + 2], rtol=1e-12, atol=1e-12)
    assert cmd[I_GAIN] >= config.controller.k
    assert cmd[I_D] > 0.0
    assert 0.0 < cmd[I_EPS] < 1.0


def test_saturation_case_is_really_saturated(config: TeleopConfig) -> None:
    st = _tracked(config)
    s, out = st.state.copy(), np.zeros_like(st.out)
    s[S_Q:S_Q + 2], s[S_QD:S_QD + 2] = (3.0, -2.0), (9.0, -9.0)
    side_control(st.controller.vector, st.controller.centers, s, st.t, config.dt, out)
    assert np.all(np.abs(out[O_TAU_RAW:O_TAU_RAW + 2]) > config.controller.torque_limit)


def test_the_rbf_part_reaches_the_gain(config: TeleopConfig) -> None:
    st = _tracked(config, steps=4000)
    cmd = command_from_controller(st.controller.vector, st.state, st.out, st.t)
    assert st.out[O_SIG2] > 0.0
    assert st.estimates[0] > 0.0
    assert cmd[I_GAIN] > config.controller.k


def _command(**values: float) -> np.ndarray:
    cmd = np.array([1.0, 0.5, 0.0, 0.0, 5.0, 100.0, 1.0, 0.0])
    for name, v in values.items():
        cmd[COMMAND_FIELDS.index(name)] = v
    return cmd


@pytest.mark.parametrize('gain', [1e9, 1e300])
def test_torque_is_within_the_limit_whatever_the_gain(gain: float) -> None:
    tau = np.zeros(2)
    for x, sign in (([0.0, 0.0, 0.0, 0.0], 1.0), ([2.0, 1.0, 0.0, 0.0], -1.0)):
        assert impedance_torque(_command(gain=gain), np.array(x), 200.0, tau)
        np.testing.assert_array_equal(tau, [sign * 200.0, sign * 200.0])


@pytest.mark.parametrize('field', ['gain', 'd_hat', 'q_ref1', 'lambda'])
@pytest.mark.parametrize('bad', [math.nan, math.inf])
def test_a_law_that_is_not_finite_gives_zero_torque(field: str, bad: float) -> None:
    tau = np.array([7.0, 7.0])
    assert not impedance_torque(_command(**{field: bad}), np.array([0.0, 0.0, 0.1, 0.0]),
                                200.0, tau)
    np.testing.assert_array_equal(tau, [0.0, 0.0])


def test_check_accepts_a_valid_command_and_its_bounds(config: TeleopConfig) -> None:
    safety = config.safety
    assert check_command(safety, list(_command())) is None
    assert check_command(safety, list(_command(gain=0.0, d_hat=0.0, eps=0.0, **{'lambda': 0.0}))
                         ) is None
    edge = _command(q_ref1=safety.position_max[0], qd_ref2=-safety.velocity_limit)
    assert check_command(safety, list(edge)) is None


@pytest.mark.parametrize(('cmd', 'reason'), [
    (list(range(COMMAND_SIZE - 1)), Reason.SHAPE),
    (list(range(COMMAND_SIZE + 1)), Reason.SHAPE),
    (['a'] * COMMAND_SIZE, Reason.SHAPE),
    (None, Reason.SHAPE),
    (list(_command(eps=math.nan)), Reason.NON_FINITE),
    (list(_command(gain=math.inf)), Reason.NON_FINITE),
    (list(_command(q_ref2=7.0)), Reason.POSITION),
    (list(_command(qd_ref1=50.5)), Reason.VELOCITY),
    (list(_command(gain=-1e-9)), Reason.GAIN),
    (list(_command(d_hat=-1.0)), Reason.GAIN),
    (list(_command(eps=-1e-12)), Reason.GAIN),
    (list(_command(**{'lambda': -5.0})), Reason.GAIN),
])
def test_check_refuses_a_bad_command(config: TeleopConfig, cmd: object, reason: Reason) -> None:
    assert check_command(config.safety, cmd) is reason


def test_command_layout_indices_name_their_fields() -> None:
    assert COMMAND_FIELDS[I_QREF:I_QREF + 2] == ('q_ref1', 'q_ref2')
    assert COMMAND_FIELDS[I_QDREF:I_QDREF + 2] == ('qd_ref1', 'qd_ref2')
    assert [COMMAND_FIELDS[i] for i in (I_LAMBDA, I_GAIN, I_D, I_EPS)] == [
        'lambda', 'gain', 'd_hat', 'eps']


def test_arm_runs_the_law_at_every_step(config: TeleopConfig) -> None:
    """advance(n) under an impedance command = n steps, each with the law at that step's state."""
    cmd = _command(q_ref1=1.0, q_ref2=0.4, gain=60.0)
    a, b = ArmStepper(config, Side.MASTER), ArmStepper(config, Side.MASTER)
    a.command_impedance(cmd)
    a.advance(40)
    tau = np.zeros(2)
    for _ in range(40):
        impedance_torque(cmd, b.x, config.controller.torque_limit, tau)
        b.command(tau.copy())
        b.advance(1)
    np.testing.assert_allclose(a.x, b.x, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(a.tau, tau)
    assert a.k == 40
    assert a.impedance_faults == 0


def test_a_torque_command_replaces_the_impedance_command(config: TeleopConfig) -> None:
    a, b = ArmStepper(config, Side.SLAVE), ArmStepper(config, Side.SLAVE)
    a.command_impedance(_command(gain=60.0))
    a.command((1.0, -2.0))
    b.command((1.0, -2.0))
    a.advance(20)
    b.advance(20)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.impedance is None


def test_arm_counts_the_steps_whose_law_is_not_finite(config: TeleopConfig) -> None:
    """An unchecked non-finite command gives zero torque at every step, counted."""
    a, b = ArmStepper(config, Side.MASTER), ArmStepper(config, Side.MASTER)
    a.command_impedance(_command(gain=math.inf))
    a.advance(12)
    b.advance(12)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.tau, [0.0, 0.0])
    assert a.impedance_faults == 12


def test_arm_refuses_a_command_of_the_wrong_length(config: TeleopConfig) -> None:
    from teleop_core.errors import SampleError

    with pytest.raises(SampleError, match='8 elements'):
        ArmStepper(config, Side.MASTER).command_impedance([0.0] * 3)
