"""The ``driver`` backend of the side node: an external arm over the ros2_control topic interface.

The controller runs once per measurement received on ``<side>/joint_states`` and publishes the
effort on ``<side>/effort_controller/commands`` (std_msgs/Float64MultiArray ``[tau1, tau2]``).
Before it runs, the measurement is predicted with the arm model to when the command will act
(parameter ``driver_prediction_lead``; docs/driver.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from teleop_core.controller import O_TAU
from teleop_core.errors import SampleError
from teleop_core.validate import vec2
from teleop_runtime.cdr import decode_joint_state
from teleop_runtime.node_log import log
from teleop_runtime.runner import NodeThread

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
        self._refused = 0
        self._max_prediction = 0
        self.threads: list[NodeThread] = []
        node.create_subscription(JointState, node.params.topics.joint_states, self._on_measured,
                                 node.qos, raw=True)
        # Without measurements nothing else takes the inputs; keep the held samples fresh and
        # the reader history from overflowing while the driver is silent.
        node.create_timer(_DRAIN_PERIOD_S, lambda: node.take_inputs(node.now()))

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
            q, qd = vec2(q_raw, 'measured q'), vec2(qd_raw, 'measured qd')
        except (ValueError, SampleError) as exc:
            self._refused += 1
            log(node).error(f'measurement refused: {exc}', throttle_duration_sec=1.0)
            return
        if stamp < node.start_time.ns:
            return
        node.ticks.mark(now)
        q, qd, k_target = self._predict(q, qd, node.step_due(stamp), now)
        st = node.stepper
        tau = st.control(q, qd, max(1, k_target - st.k))
        self._cmd.data = [float(tau[0]), float(tau[1])]
        self._cmd_pub.publish(self._cmd)
        node.sample_published()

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
        """Refused measurements and the longest prediction (steps)."""
        return {'max_steps_per_tick': self._max_prediction,
                'refused_measurements': self._refused}

    def stop(self) -> None:
        """Nothing to stop: no thread of its own."""
