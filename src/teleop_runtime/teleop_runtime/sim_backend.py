"""The ``sim`` backend of the side node: the built-in arm model, stepped on a loop thread.

A loop thread wakes on a ``loop_rate`` grid from the scenario start, the way a ros2_control
update loop does: it takes every input that has arrived since its last pass, advances the stepper
to each input's arrival step and applies it there, then advances to the step the ROS clock says
is due (:class:`teleop_core.catch_up.CatchUp`), publishing ``<side>/joint_states`` at every
sample boundary (``timing.publish_rate``), stamped with the step time of the sample. The stepper
runs under the node's mode supervisor (:class:`teleop_runtime.guarded_stepper.GuardedStepper`):
a chunk stops at the link watchdog's deadline, and a held or faulted side steps its hold. Jitter is
caught up without drift and each input is held from the step at which it arrived, however late
the loop took it; the executor thread only serves parameters.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from sensor_msgs.msg import JointState

from teleop_core.catch_up import CatchUp
from teleop_core.controller import O_TAU
from teleop_core.topics import joint_names
from teleop_runtime.cdr import JointStateCodec
from teleop_runtime.runner import NodeThread

if TYPE_CHECKING:
    from teleop_runtime.side_node import SideNode

__all__ = ['SimBackend']

_IDLE_PERIOD_S = 0.01
"""Loop period while the start time is not set (inputs are still taken, so none pile up)."""


class SimBackend:
    """The built-in arm model of ``node``, stepped to the clock on a thread of its own."""

    def __init__(self, node: SideNode):
        self._node = node
        self._loop_ns = round(1e9 / node.params.loop_rate)
        self._codec = JointStateCodec(joint_names(node.side.value))
        self._pub = node.create_publisher(JointState, node.params.topics.joint_states, node.qos)
        self._catch_up = CatchUp(node.config.publish_every)
        self._running = True
        self.threads = [NodeThread(node.context, self._loop, f'{node.side.value}-loop')]
        self._max_chunk = 0
        self._max_lag_ns = 0
        self._late_inputs = 0
        self._max_late_ns = 0

    def start(self) -> None:
        """Start the loop thread."""
        for thread in self.threads:
            thread.start()

    def at_input(self, arrival_ns: int) -> None:
        """Advance to the input's arrival step, so that it is held from there.

        Inputs from before the scenario start are held from step 0.
        """
        start_ns = self._node.start_time.ns
        if arrival_ns < start_ns:
            return
        self._advance_to(arrival_ns)
        late = self._node.stepper.t_ns - (arrival_ns - start_ns)
        if late > self._node.stepper.h_ns:
            # Taken after the stepper passed its arrival: held from the next step.
            self._late_inputs += 1
            self._max_late_ns = max(self._max_late_ns, late)

    def _advance_to(self, now: int) -> None:
        """Advance to the last step due at ``now``, publishing every sample boundary crossed."""
        node = self._node
        guarded = node.guarded
        chunk = self._catch_up.run(guarded, node.step_due(now), self._publish_sample,
                                   guarded.next_event)
        if chunk is None:
            return
        self._max_chunk = max(self._max_chunk, chunk)
        self._max_lag_ns = max(self._max_lag_ns,
                               now - node.start_time.ns - node.stepper.t_ns)

    def _publish_sample(self) -> None:
        node = self._node
        st = node.stepper
        s, o = st.state, st.out
        self._pub.publish(self._codec.encode(node.start_time.ns + st.t_ns, s[0], s[1], s[2],
                                             s[3], o[O_TAU], o[O_TAU + 1]))
        node.sample_published()

    def _cycle(self) -> None:
        """One pass of the loop: take the inputs, then advance to the clock."""
        node = self._node
        now = node.now()
        node.ticks.mark(now)
        self._advance_to(node.take_inputs(now))

    def _loop(self) -> None:
        """The loop thread: wake on the ``loop_rate`` grid from the start, cycle."""
        node, period = self._node, self._loop_ns
        start = node.start_time
        while self._running and node.context.ok():
            if not start.is_set:
                node.take_inputs(node.now())
                time.sleep(_IDLE_PERIOD_S)
                continue
            self._cycle()
            now = node.now()
            wake = start.ns + ((now - start.ns) // period + 1) * period
            # Capped so that a jump of a simulated clock cannot put the loop to sleep.
            time.sleep(min(wake - now, period) * 1e-9)

    def stats(self) -> dict[str, object]:
        """Largest catch-up (steps), lag behind the clock and inputs taken late."""
        return {'max_steps_per_tick': self._max_chunk, 'max_lag_ms': self._max_lag_ns * 1e-6,
                'late_inputs': self._late_inputs,
                'max_input_lateness_ms': self._max_late_ns * 1e-6}

    def stop(self) -> None:
        """Stop the loop thread (waits up to 2 s for it)."""
        self._running = False
        for thread in self.threads:
            if thread.is_alive():
                thread.join(timeout=2.0)
