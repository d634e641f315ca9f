"""Test harness for the DDS integration tests: real node processes, no mocks of rclpy or DDS.

This is the two-phase pattern of launch_testing written with pytest: start processes, wait for
their topics, check behaviour while they run (a :class:`Probe` subscribes in the test process),
then stop them with SIGINT and check their exit codes. Every test uses its own
``ROS_DOMAIN_ID`` and every process runs in its own process group, killed in a ``finally``.
"""

from __future__ import annotations

import contextlib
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

from teleop_bringup.workspace import package_dirs
from teleop_core.config import load_config
from teleop_core.stepper import warm_kernels as _warm

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / 'config' / 'teleop.yaml'


def child_env(domain_id: int) -> dict[str, str]:
    """Environment of a node process: this worktree's packages first, an isolated domain."""
    env = dict(os.environ)
    paths = [str(p) for p in package_dirs(REPO / 'src')]
    env['PYTHONPATH'] = os.pathsep.join([*paths, env.get('PYTHONPATH', '')])
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    return env


@dataclass
class Proc:
    """A child process in its own process group, with its output captured to a file."""

    name: str
    argv: list[str]
    log: Path
    popen: subprocess.Popen[bytes] | None = None

    def start(self, env: dict[str, str]) -> None:
        """Start it."""
        with self.log.open('wb') as out:
            self.popen = subprocess.Popen(self.argv, env=env, stdout=out,
                                          stderr=subprocess.STDOUT, start_new_session=True)

    @property
    def pid(self) -> int:
        """Process id (also the process group id)."""
        assert self.popen is not None
        return self.popen.pid

    def output(self) -> str:
        """Everything it printed so far."""
        return self.log.read_text(encoding='utf-8', errors='replace')

    def running(self) -> bool:
        """Whether it is still alive."""
        return self.popen is not None and self.popen.poll() is None

    def wait_for_output(self, text: str, timeout: float) -> None:
        """Wait until it has printed ``text``; fail at once if it exits first."""
        deadline = time.monotonic() + timeout
        while text not in self.output():
            assert self.running(), f'{self.name} exited before printing {text!r}:\n' + \
                self.output()
            assert time.monotonic() < deadline, f'{self.name}: no {text!r} in {timeout:g} s:\n' + \
                self.output()
            time.sleep(0.1)

    def send(self, sig: int) -> None:
        """Send ``sig`` to its process group."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.pid, sig)

    def wait(self, timeout: float) -> int | None:
        """Exit code, or None if it is still running after ``timeout``."""
        assert self.popen is not None
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 8.0) -> int:
        """Send ``sig``, wait; kill the group if it does not end. Returns the exit code."""
        if self.popen is None:
            return 0
        if self.popen.poll() is None:
            self.send(sig)
        code = self.wait(timeout)
        if code is None:
            self.send(signal.SIGKILL)
            code = self.popen.wait(5.0)
            return -9 if code == 0 else code
        self.send(signal.SIGKILL)  # nothing may survive in the group
        return code


def node_argv(module: str, *params: str, config: Path | None = CONFIG) -> list[str]:
    """``python -m module --ros-args [--params-file config] -p ...`` (the entry point main)."""
    argv = [sys.executable, '-m', module, '--ros-args']
    if config is not None:
        argv += ['--params-file', str(config)]
    for p in params:
        argv += ['-p', p]
    return argv


@contextmanager
def processes(procs: Sequence[Proc], domain_id: int) -> Iterator[Sequence[Proc]]:
    """Start ``procs``; on exit kill whatever is still running (no orphans, ever)."""
    env = child_env(domain_id)
    try:
        for p in procs:
            p.start(env)
        yield procs
    finally:
        for p in procs:
            if p.running():
                p.send(signal.SIGKILL)
                p.wait(5.0)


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
