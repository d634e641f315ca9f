"""Supervision of the node processes of a run: start, discovery, common start time, run, stop.

The launcher starts every node idle (``start_time_ns = -1``), waits until each is discovered
and every recorded topic is connected to the recorder, then gives the timed nodes one start time
a little ahead (``lead``), so that all of them, and the bag, share t = 0. It then waits for the
scenario to end or for a node to die, and stops the nodes in order.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import time
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import try_shutdown

from teleop_bringup import stop_signals
from teleop_bringup.plan import RECORDER, stop_order
from teleop_bringup.processes import NodeProcess
from teleop_bringup.security import LAUNCHER_PROBE
from teleop_core.stalls import StallMonitor
from teleop_core.topics import RUN_TOPICS
from teleop_runtime.errors import LaunchError

__all__ = ['RECORDER_INBOX', 'RunOutcome', 'discover_and_start', 'set_start_time', 'start_nodes',
           'stop_launched', 'stop_nodes', 'supervise', 'wait_for_end', 'wait_for_graph',
           'wait_for_nodes', 'wait_until_spinning']

RECORDER_INBOX = 'recorder_inbox'
"""Graph name of the node that holds the recorder's subscriptions (teleop_runtime.inbox)."""

_POLL = 0.05  # s between two looks at the graph or at the processes


@dataclass
class RunOutcome:
    """How a supervised run ended."""

    start_ns: int = 0
    """The common scenario start (ROS time, ns); 0 if it was never set."""
    died: NodeProcess | None = None
    """The node that died while the scenario ran."""
    failure: str | None = None
    """Why the start-up failed (a node died, was not discovered or refused the start time)."""
    stopped_by: int | None = None
    """The stop signal that interrupted the run (SIGINT, SIGTERM or SIGHUP)."""
    sites: dict[str, Any] = field(default_factory=dict)
    """Of a two-site run: the clock offset and the other site's node statistics."""

    @property
    def interrupted(self) -> bool:
        """Whether a stop signal interrupted the run."""
        return self.stopped_by is not None


_launched: list[NodeProcess] = []
"""Every process :func:`start_nodes` started, so that :func:`stop_launched` finds them all."""


def start_nodes(procs: Sequence[NodeProcess], envs: Mapping[str, Mapping[str, str]]) -> None:
    """Start ``procs`` in order, each with ``envs[name]``; on any failure stop those started."""
    try:
        for proc in procs:
            _launched.append(proc)
            proc.start(envs[proc.name])
            print(f'  started {proc.name} (pid {proc.pid})', flush=True)
    except BaseException:
        stop_nodes(procs)
        raise


def stop_nodes(procs: Sequence[NodeProcess]) -> None:
    """Stop the started ones in stop order (:func:`teleop_bringup.plan.stop_order`).

    A stop signal cannot break it off (:func:`teleop_bringup.stop_signals.stopping`); a repeated
    one kills the nodes still running, except the recorder, which is always given the time to
    close the bag.
    """
    with stop_signals.stopping():
        for proc in stop_order(procs):
            if proc.started:
                proc.stop(hurry=None if proc.name == RECORDER else stop_signals.hurried)


def stop_launched() -> None:
    """Stop whatever :func:`start_nodes` started and is still running (the last safety net)."""
    stop_nodes([p for p in _launched if p.running()])


def supervise(procs: Sequence[NodeProcess], timed: Collection[str], *, domain_id: int,
              startup_timeout: float, lead: float, duration: float,
              monitor: StallMonitor | None = None,
              begin: Callable[[], int] | None = None) -> RunOutcome:
    """Run the started ``procs`` through the scenario and stop them, whatever happens.

    :param timed: names of the nodes that get the common start time.
    :param monitor: host-stall monitor, running while the scenario runs.
    :param begin: discovers the nodes and sets their start time, which it returns (default:
        :func:`discover_and_start`; a site of a two-site run brings its own).
    """
    outcome = RunOutcome()
    try:
        if begin is None:
            outcome.start_ns = discover_and_start(procs, timed, domain_id, startup_timeout,
                                                  lead)
        else:
            outcome.start_ns = begin()
        print(f'running for {duration:g} s ...', flush=True)
        if monitor is not None:
            monitor.start()
        outcome.died = wait_for_end(procs, outcome.start_ns + round(duration * 1e9))
    except LaunchError as exc:
        print(f'teleop-launch: {exc}', file=sys.stderr)
        outcome.failure = str(exc)
    except KeyboardInterrupt as exc:
        outcome.stopped_by = getattr(exc, 'signum', signal.SIGINT)
        with contextlib.suppress(OSError):  # after SIGHUP the terminal may be gone
            print(f'teleop-launch: {signal.Signals(outcome.stopped_by).name}: stopping the '
                  'nodes', file=sys.stderr, flush=True)
    finally:
        if monitor is not None:
            monitor.stop()
        stop_nodes(procs)
    return outcome


def wait_for_end(procs: Iterable[NodeProcess], end_ns: int) -> NodeProcess | None:
    """Wait until ``end_ns`` (wall clock, ns); return the first node that died before it."""
    procs = list(procs)
    while time.time_ns() < end_ns:
        dead = [p for p in procs if p.poll() is not None]
        if dead:
            return dead[0]
        time.sleep(_POLL)
    return None


def discover_and_start(procs: Sequence[NodeProcess], timed: Collection[str], domain_id: int,
                       timeout: float, lead: float) -> int:
    """Wait until every node is discovered, then give the timed ones a common start time.

    :returns: the start time (ROS time, ns).
    :raises LaunchError: a node died, was not discovered in time, or refused the start time.
    """
    ctx = Context()
    # No rclpy signal handlers: the launcher's own (teleop_bringup.stop_signals) stop the run.
    rclpy.init(context=ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        probe = rclpy.create_node(LAUNCHER_PROBE, context=ctx,
                                  start_parameter_services=False, enable_rosout=False)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(probe)
        deadline = time.monotonic() + timeout
        wait_for_nodes(probe, procs, deadline, timeout)
        wait_for_graph(probe, procs, deadline)
        clients = wait_until_spinning(probe, executor, [p.name for p in procs], deadline)
        start_ns = time.time_ns() + round(lead * 1e9)
        set_start_time(executor, {n: c for n, c in clients.items() if n in timed}, start_ns)
        executor.shutdown()
        probe.destroy_node()  # type: ignore[no-untyped-call]
        return start_ns
    finally:
        try_shutdown(context=ctx)


def _raise_if_died(procs: Iterable[NodeProcess]) -> None:
    """:raises LaunchError: naming the first node that has exited."""
    dead = [p for p in procs if p.poll() is not None]
    if dead:
        raise LaunchError(f"node '{dead[0].name}' died during start-up (exit code "
                          f'{dead[0].returncode}); see {dead[0].log}')


def wait_for_nodes(probe: Node, procs: Sequence[NodeProcess], deadline: float,
                   timeout: float, others: Collection[str] = ()) -> None:
    """Wait until the graph lists every node of ``procs`` and ``others`` (another site's)."""
    names = {p.name for p in procs} | set(others)
    while True:
        _raise_if_died(procs)
        missing = names - set(probe.get_node_names())
        if not missing:
            return
        if time.monotonic() > deadline:
            raise LaunchError(f"node(s) {', '.join(sorted(missing))} not discovered after "
                              f'{timeout:g} s')
        time.sleep(2 * _POLL)


def wait_for_graph(probe: Node, procs: Sequence[NodeProcess], deadline: float) -> None:
    """Wait until every recorded topic has a publisher and the recorder among its subscribers.

    The bag must hold each topic from t = 0: a reader matched after the first samples gets them
    late (retransmitted from the writer's history) or not at all.
    """
    while True:
        missing = []
        for topic in RUN_TOPICS:
            full = f'/{topic}'
            subs = {i.node_name for i in probe.get_subscriptions_info_by_topic(full)}
            if not probe.count_publishers(full) or RECORDER_INBOX not in subs:
                missing.append(full)
        if not missing:
            return
        _raise_if_died(procs)
        if time.monotonic() > deadline:
            raise LaunchError(f"topic(s) {', '.join(missing)} not connected (a publisher and "
                              'the recorder) before the start-up timeout')
        time.sleep(_POLL)


def wait_until_spinning(probe: Node, executor: SingleThreadedExecutor, names: Sequence[str],
                         deadline: float) -> dict[str, AsyncParameterClient]:
    """Parameter clients of ``names``, once every node answers one parameter request.

    A node answers its parameter services once its constructor is done and it spins.
    """
    clients = {n: AsyncParameterClient(probe, n) for n in names}
    for name, client in clients.items():
        if not client.wait_for_services(timeout_sec=max(1.0, deadline - time.monotonic())):
            raise LaunchError(f"node '{name}' offers no parameter service")
    for fut in [c.get_parameters(['use_sim_time']) for c in clients.values()]:
        executor.spin_until_future_complete(fut, timeout_sec=max(1.0, deadline - time.monotonic()))
    return clients


def set_start_time(executor: SingleThreadedExecutor,
                    clients: Mapping[str, AsyncParameterClient], start_ns: int) -> None:
    """Set ``start_time_ns`` on every node of ``clients``.

    :raises LaunchError: a node did not answer or refused the value.
    """
    param = Parameter('start_time_ns', Parameter.Type.INTEGER,  # type: ignore[no-untyped-call]
                      start_ns)
    futures = {n: c.set_parameters([param]) for n, c in clients.items()}
    for name, fut in futures.items():
        executor.spin_until_future_complete(fut, timeout_sec=5.0)
        result = fut.result()  # type: ignore[no-untyped-call]
        if result is None or not result.results[0].successful:
            reason = 'no answer' if result is None else result.results[0].reason
            raise LaunchError(f"node '{name}' refused the start time: {reason}")
