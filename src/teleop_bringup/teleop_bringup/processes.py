"""One child process in its own process group, output to a log file, stopped with escalation.

The launcher starts every node this way, and so does the DDS test harness: a new session makes
the child the leader of its own process group, so a signal reaches everything it may have
started, and a stop that escalates SIGINT -> SIGTERM -> SIGKILL ends even a node that hangs in
its shutdown.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

__all__ = ['NodeProcess']


class NodeProcess:
    """A child process: its name, command line and log file (stdout and stderr together).

    :param name: what messages call it (the node name for the launcher).
    :param argv: the command line.
    :param log: file that receives its output (created, or truncated, by :meth:`start`).
    """

    def __init__(self, name: str, argv: Sequence[str], log: Path):
        self.name = name
        self.argv = list(argv)
        self.log = log
        self.popen: subprocess.Popen[bytes] | None = None
        self.returncode: int | None = None
        self.forced = False
        """Whether :meth:`stop` needed more than its first signal."""

    def start(self, env: Mapping[str, str]) -> None:
        """Start it as the leader of a new session (and so of a new process group)."""
        with self.log.open('wb') as out:
            self.popen = subprocess.Popen(self.argv, env=dict(env), stdout=out,
                                          stderr=subprocess.STDOUT, start_new_session=True)

    @property
    def pid(self) -> int:
        """Process id, also the id of its process group.

        :raises RuntimeError: it has not been started.
        """
        if self.popen is None:
            raise RuntimeError(f'{self.name} has not been started')
        return self.popen.pid

    @property
    def started(self) -> bool:
        """Whether :meth:`start` has run."""
        return self.popen is not None

    def poll(self) -> int | None:
        """Exit code if it has ended, else None (also None when never started)."""
        if self.popen is not None:
            self.returncode = self.popen.poll()
        return self.returncode

    def running(self) -> bool:
        """Whether it has been started and has not ended."""
        return self.popen is not None and self.poll() is None

    def send(self, sig: int) -> None:
        """Send ``sig`` to its whole process group (nothing if the group is gone)."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.pid, sig)

    def wait(self, timeout: float | None = None) -> int | None:
        """Exit code, or None if it is still running after ``timeout`` seconds."""
        if self.popen is None:
            return None
        try:
            self.returncode = self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return None
        return self.returncode

    def stop(self, first: int = signal.SIGINT, grace: float = 5.0, escalate: float = 3.0,
             hurry: Callable[[], bool] | None = None) -> int:
        """Send ``first``, then SIGTERM, then SIGKILL to the group until it ends.

        :param grace: seconds it gets to end after ``first``.
        :param escalate: seconds it gets after each further signal.
        :param hurry: when it turns true (the user insists), SIGKILL at once.
        :returns: its exit code (0 when it was never started). :attr:`forced` tells whether it
            needed more than ``first``.
        """
        if self.popen is None:
            return 0
        steps = [(first, grace)] + [(s, escalate) for s in (signal.SIGTERM, signal.SIGKILL)
                                    if s != first]
        for i, (planned, wait) in enumerate(steps):
            if self.poll() is not None:
                break
            sig = signal.SIGKILL if hurry is not None and hurry() else planned
            self.forced = i > 0 or sig != first
            self.send(sig)
            if sig == signal.SIGKILL or self._wait_unless(wait, hurry):
                break
        code = self.popen.wait()
        self.send(signal.SIGKILL)  # whatever is left in the group (a node never forks)
        self.returncode = code
        return code

    def _wait_unless(self, timeout: float, hurry: Callable[[], bool] | None) -> bool:
        """Wait up to ``timeout`` s for the end; False early when ``hurry`` turns true."""
        if hurry is None:
            return self.wait(timeout) is not None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.wait(min(0.05, max(0.0, deadline - time.monotonic()))) is not None:
                return True
            if hurry():
                return False
        return False

    def kill(self, timeout: float = 5.0) -> int | None:
        """SIGKILL to the group at once and wait for it; the exit code, None if still there."""
        if self.popen is None:
            return None
        self.send(signal.SIGKILL)
        return self.wait(timeout)
