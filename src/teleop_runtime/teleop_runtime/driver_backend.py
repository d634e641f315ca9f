"""The ``driver`` backend of the side node: an external arm over the ros2_control topic interface.

The controller runs once per measurement received on ``<side>/joint_states`` and publishes the
effort on ``<side>/effort_controller/commands`` (std_msgs/Float64MultiArray ``[tau1, tau2]``).
Before it runs, the measurement is predicted with the arm model to when the command will act
(parameter ``driver_prediction_lead``; docs/driver.md). With ``driver_command: impedance`` the side
sends, while it tracks, the feedback law's reference and gains on ``<side>/impedance_controller/
commands`` instead (:mod:`teleop_core.impedance`), and the driver runs the law at its own rate;
the hold law, its ramps and the watchdog's zero effort are still effort commands.

A measurement is checked like every input (refused ones are counted and never reach the
controller); the command goes through the node's mode supervisor, so it is finite and bounded,
and the hold law's while the link is lost. A watchdog timer publishes zero effort (what a
ros2_control driver expects of a silent controller) and puts the side in hold when no fresh
measurement arrives within ``safety.state_timeout``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from teleop_core.controller import O_TAU
from teleop_core.impedance import COMMAND_FIELDS, COMMAND_SIZE, command_from_controller
from teleop_core.plausibility import local_state_gate
from teleop_runtime.cdr import decode_joint_state
from teleop_runtime.qos import newest_only
from teleop_runtime.runner import NodeThread
from teleop_runtime.side_mode import Mode

if TYPE_CHECKING:
    from teleop_runtime.side_node import SideNode

__all__ = ['DriverBackend']

_DRAIN_PERIOD_S = 0.05
"""Period of the timer that takes the inputs while no measurement arrives, s."""

_MAX_PREDICTION_STEPS = 40
"""Longest prediction of a measurement (40 steps = 10 ms at the default dt)."""


class DriverBackend:
    """Commands an external arm from its measurements; see the module docstring."""

    def __init__(self, node: SideNode):
        self._node = node
        self._lead_ns = round(node.params.driver_prediction_lead * 1e9)  # < 0: no prediction
        self._h_s = node.stepper.h_ns * 1e-9
        self._cmd = Float64MultiArray()
        self._cmd_pub = node.create_publisher(Float64MultiArray, node.params.topics.command,
                                              node.qos)
        self._imp = Float64MultiArray()
        self._imp.layout.dim = [MultiArrayDimension(label=','.join(COMMAND_FIELDS),
                                                    size=COMMAND_SIZE, stride=COMMAND_SIZE)]
        # Created in either case, so that a driver-mode side has one graph (the SROS2 policy).
        self._imp_pub = node.create_publisher(Float64MultiArray,
                                              node.params.topics.impedance_command, node.qos)
        self._impedance = node.params.driver_command == 'impedance'
        self._impedance_commands = 0
        self._max_prediction = 0
        self._state_timeout_ns = round(node.config.safety.state_timeout * 1e9)
        self._gate = local_state_gate(node.config)
        self._last_measured: int | None = None
        self._zero_commands = 0
        self.threads: list[NodeThread] = []
        # Keep-last 1: a controller acts on the newest state only. With the node's depth, a side
        # that fell behind worked through a backlog of stale measurements for the rest of the
        # run, refusing each and holding, on this loaded 2-core host (docs/driver.md).
        node.create_subscription(JointState, node.params.topics.joint_states, self._on_measured,
                                 newest_only(node.qos), raw=True)
        # Without measurements nothing else takes the inputs; keep the held samples fresh and
        # the reader history from overflowing while the driver is silent.
        node.create_timer(_DRAIN_PERIOD_S, lambda: node.take_inputs(node.now()))
        node.create_timer(max(1e-3, node.config.safety.state_timeout / 2), self._watch_state)

    def _watch_state(self) -> None:
        """Zero effort and hold while no fresh measurement has arrived within the timeout."""
        node = self._node
        now = node.now()
        start = node.start_time
        if not start.is_set or now < start.ns:
            return
        last = start.ns if self._last_measured is None else self._last_measured
        if now - last <= self._state_timeout_ns:
            return
        sup, t_ns = node.supervisor, max(node.stepper.t_ns, node.step_due(now) * node.stepper.h_ns)
        if sup.set_link(t_ns, False):
            node.mode_changed(sup.mode, t_ns)
        sup.applied((0.0, 0.0))
        self._cmd.data = [0.0, 0.0]
        self._cmd_pub.publish(self._cmd)
        self._zero_commands += 1

    def start(self) -> None:
        """Nothing to start: the subscription and the timer drive it."""

    def at_input(self, arrival_ns: int) -> None:
        """Nothing to do: the last input is held for the next command."""

    def _on_measured(self, data: bytes) -> None:
        node = self._node
        now = node.now()
        node.take_inputs(now)
        try:
            stamp, q_raw, qd_raw, _ = decode_joint_state(data)
        except ValueError as exc:
            node.refuse('joint_states', 'malformed', str(exc))
            return
        reason = self._gate.check_state(stamp, now, q_raw, qd_raw)
        if reason is not None:
            node.refuse('joint_states', reason, f'stamp {stamp} ns, q {q_raw}, qd {qd_raw}')
            return
        if stamp < node.start_time.ns:
            return
        self._last_measured = now
        node.ticks.mark(now)
        q, qd, k_target = self._predict(np.array(q_raw), np.array(qd_raw),
                                        node.step_due(stamp), now)
        tau, t_ns = self._command(q, qd, k_target)
        if self._impedance and self._tracking(t_ns):
            st = node.stepper
            self._imp.data = command_from_controller(st.controller.vector, st.state, st.out,
                                                     t_ns * 1e-9)
            self._imp_pub.publish(self._imp)
            self._impedance_commands += 1
        else:
            self._cmd.data = [tau[0], tau[1]]
            self._cmd_pub.publish(self._cmd)
        node.sample_published()

    def _tracking(self, t_ns: int) -> bool:
        """The controller's own law applies at ``t_ns``: tracking and no ramp under way."""
        sup = self._node.supervisor
        return sup.mode is Mode.TRACK and not sup.ramping(t_ns)

    def _command(self, q: np.ndarray, qd: np.ndarray, k_target: int
                 ) -> tuple[tuple[float, float], int]:
        """The supervised torque at step ``k_target`` (the controller's only when tracking).

        Returns it with the time (ns) at which the controller's period ends.
        """
        node = self._node
        st, sup = node.stepper, node.supervisor
        n = max(1, k_target - st.k)
        t_ns = (st.k + n) * st.h_ns
        if sup.set_link(t_ns, node.link_watch.fresh(t_ns)):
            node.mode_changed(sup.mode, t_ns)
        mode = sup.mode
        ctrl = None
        if sup.runs_controller:
            raw = st.control(q, qd, n)
            ctrl = (float(raw[0]), float(raw[1]))
        else:
            st.k += n  # holding: time goes on, the controller and its adaptive laws do not run
        tau = sup.torque(t_ns, (float(qd[0]), float(qd[1])), ctrl)
        if sup.mode is not mode:
            node.mode_changed(sup.mode, t_ns)
        st.out[O_TAU], st.out[O_TAU + 1] = tau
        return tau, t_ns

    def _predict(self, q: np.ndarray, qd: np.ndarray, k_meas: int, now: int
                 ) -> tuple[np.ndarray, np.ndarray, int]:
        """The measured state at step ``k_meas`` predicted to when the command will act.

        That is the measurement's age plus the expected command transit; the arm model is
        integrated under the torque it holds meanwhile. A measurement older than
        :data:`_MAX_PREDICTION_STEPS` (a backlog after a stall) is used as it is. Returns
        (q, qd, the step they are at).
        """
        if self._lead_ns < 0:
            return q, qd, k_meas
        node = self._node
        k_act = node.step_due(now + self._lead_ns)
        if k_act - k_meas > _MAX_PREDICTION_STEPS:
            return q, qd, k_meas
        self._max_prediction = max(self._max_prediction, k_act - k_meas)
        if k_act <= k_meas:
            return q, qd, k_meas
        st = node.stepper
        x = np.concatenate((q, qd))
        st.arm.advance(x, st.out[O_TAU:O_TAU + 2], k_meas, k_act - k_meas, self._h_s)
        return x[:2], x[2:], k_act

    def stats(self) -> dict[str, object]:
        """Refused measurements, the longest prediction (steps), zero and impedance commands."""
        return {'max_steps_per_tick': self._max_prediction,
                'refused_measurements': self._node.refusals.by_input.get('joint_states', 0),
                'zero_effort_commands': self._zero_commands,
                'driver_command': self._node.params.driver_command,
                'impedance_commands': self._impedance_commands}

    def stop(self) -> None:
        """Nothing to stop: no thread of its own."""
