"""Test harness for the DDS integration tests: real node processes, no mocks of rclpy or DDS.

This is the two-phase pattern of launch_testing written with pytest: start processes, wait for
their topics, check behaviour while they run (a :class:`Probe` subscribes in the test process),
then stop them with SIGINT and check their exit codes. Every test uses its own
``ROS_DOMAIN_ID`` and every process runs in its own process group, killed in a ``finally``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.utilities import try_shutdown

from teleop_bringup.dds_env import RANGE_ENV, DdsEnvironment, launcher_environment
from teleop_bringup.processes import NodeProcess
from teleop_bringup.workspace import package_dirs
from teleop_core.config import load_config
from teleop_core.stepper import warm_kernels as _warm
from teleop_runtime.runner import RT_PRIORITY_ENV

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / 'config' / 'teleop.yaml'


def child_env(domain_id: int) -> dict[str, str]:
    """Environment of a node process: this worktree's packages first, an isolated domain."""
    dds = DdsEnvironment({RANGE_ENV: 'LOCALHOST'})
    env = launcher_environment(os.environ, domain_id, dds, package_dirs(REPO / 'src'))
    env['PYTHONUNBUFFERED'] = '1'
    return env


class Proc(NodeProcess):
    """A child process of a test: :class:`NodeProcess` with checks on its output."""

    def output(self) -> str:
        """Everything it printed so far."""
        return self.log.read_text(encoding='utf-8', errors='replace')

    def wait_for_output(self, text: str, timeout: float) -> None:
        """Wait until it has printed ``text``; fail at once if it exits first."""
        deadline = time.monotonic() + timeout
        while text not in self.output():
            assert self.running(), f'{self.name} exited before printing {text!r}:\n' + \
                self.output()
            assert time.monotonic() < deadline, f'{self.name}: no {text!r} in {timeout:g} s:\n' + \
                self.output()
            time.sleep(0.1)

    def stop(self, first: int = signal.SIGINT, grace: float = 8.0,
             escalate: float = 3.0) -> int:
        """Send ``first``, wait ``grace`` s, then escalate; returns the exit code.

        A process that needed more than ``first`` never counts as a clean exit (-9 for 0).
        """
        code = super().stop(first, grace, escalate)
        return -9 if self.forced and code == 0 else code


def node_argv(module: str, *params: str, config: Path | None = CONFIG) -> list[str]:
    """``python -m module --ros-args [--params-file config] -p ...`` (the entry point main)."""
    argv = [sys.executable, '-m', module, '--ros-args']
    if config is not None:
        argv += ['--params-file', str(config)]
    for p in params:
        argv += ['-p', p]
    return argv


@contextmanager
def processes(procs: Sequence[Proc], domain_id: int, *,
              realtime: bool = False) -> Iterator[Sequence[Proc]]:
    """Start ``procs``; on exit kill whatever is still running (no orphans, ever).

    :param realtime: at the launcher's SCHED_RR level (:data:`RT_PRIORITY_ENV`), so that their
        1 kHz paths keep up on a loaded host (without the privilege: normal scheduling).
    """
    env = child_env(domain_id)
    if realtime:
        env[RT_PRIORITY_ENV] = '10'
    try:
        for p in procs:
            p.start(env)
        yield procs
    finally:
        for p in procs:
            if p.running():
                p.kill(5.0)


@dataclass
class Received:
    """Messages a probe took on one topic: receive time (ns) and serialized bytes."""

    times: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)


class Probe:
    """An rclpy node in the test process, on its own context and domain, spinning in a thread."""

    def __init__(self, domain_id: int, name: str = 'test_probe'):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.topics: dict[str, Received] = {}
        self._lock = threading.Lock()
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def subscribe(self, topic: str, msg_type: Any, depth: int = 1000) -> Received:
        """Record every message on ``topic`` (raw bytes, receive time)."""
        rec = Received()
        self.topics[topic] = rec

        def on_message(data: bytes) -> None:
            rec.times.append(time.time_ns())
            rec.data.append(data)

        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        with self._lock:
            self.node.create_subscription(msg_type, topic, on_message, qos, raw=True)
        return rec

    def publisher(self, topic: str, msg_type: Any, depth: int = 1000) -> Any:
        """Create a reliable publisher on ``topic``."""
        with self._lock:
            return self.node.create_publisher(
                msg_type, topic, QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE))

    def wait_for(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        """Poll ``predicate`` until true or fail the test after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')
            time.sleep(0.05)

    def wait_for_subscribers(self, publishers: Sequence[Any], timeout: float, what: str,
                             settle: float = 0.0) -> None:
        """Wait until each of this probe's ``publishers`` is matched, then ``settle`` s more.

        Samples sent before the publisher is matched do not arrive. Matched at the publisher is
        not yet matched at the subscriber: samples sent at once were seen to miss it or to
        arrive late (retransmitted), so a test that counts or times them lets discovery settle.
        """
        self.wait_for(lambda: all(p.get_subscription_count() > 0 for p in publishers), timeout,
                      what)
        time.sleep(settle)

    def wait_for_publishers(self, topics: Sequence[str], timeout: float,
                            procs: Sequence[Proc] = ()) -> None:
        """Wait until every topic has a publisher (the WaitForTopics of launch_testing)."""
        def ready() -> bool:
            for p in procs:
                if not p.running():
                    raise AssertionError(f'{p.name} died during start-up:\n{p.output()[-3000:]}')
            return all(self.node.count_publishers(t) > 0 for t in topics)
        self.wait_for(ready, timeout, f'publishers on {", ".join(topics)}')

    def close(self) -> None:
        """Stop spinning and shut the context down."""
        self._stop = True
        self._thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        try_shutdown(context=self.context)


@contextmanager
def probe(domain_id: int) -> Iterator[Probe]:
    """Open a :class:`Probe`, closed on exit."""
    p = Probe(domain_id)
    try:
        yield p
    finally:
        p.close()


def launcher_argv(*args: str) -> list[str]:
    """``python -m teleop_bringup.launcher ...`` (what the ``teleop-launch`` script runs)."""
    return [sys.executable, '-m', 'teleop_bringup.launcher', *args]


def children_of(pid: int) -> list[int]:
    """Direct children of ``pid`` (from /proc)."""
    out = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
        except OSError:
            continue
        fields = stat.rsplit(')', 1)[1].split()
        if int(fields[1]) == pid:
            out.append(int(entry.name))
    return out


def cmdline(pid: int) -> str:
    """Command line of ``pid`` ('' if it has gone)."""
    try:
        return (Path('/proc') / str(pid) / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
    except OSError:
        return ''


def warm_kernels() -> None:
    """Compile or load the numba kernels once, so node processes find them in the disk cache."""
    _warm(load_config(CONFIG))


def realtime_privilege(priority: int) -> bool:
    """Whether a process started from here may run at SCHED_FIFO ``priority``.

    Tried in a short child process, so this one keeps its scheduling: root, CAP_SYS_NICE or an
    RLIMIT_RTPRIO of at least ``priority`` all pass.
    """
    probe = f'import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param({priority}))'
    return subprocess.run([sys.executable, '-c', probe], check=False, capture_output=True,
                          timeout=30).returncode == 0
