"""One child process in its own group: its log, and a stop that escalates until it ends."""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

from teleop_bringup.processes import NodeProcess
from tests.ros_harness import Proc

# A child that says it is ready, then sleeps; ``{ignore}`` names the signals it ignores, and
# SIGINT, unless ignored, ends it cleanly (as a node's SIGINT handler does).
CHILD = '''
import os, signal, sys, time
signal.signal(signal.SIGINT, lambda *a: sys.exit(0))
for sig in {ignore}:
    signal.signal(sig, signal.SIG_IGN)
{extra}
print('ready', flush=True)
print('to stderr', file=sys.stderr, flush=True)
while True:
    time.sleep(0.05)
'''
GRANDCHILD = '''
pid = os.fork()
if pid == 0:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    while True:
        time.sleep(0.05)
print(f'grandchild {pid}', flush=True)
'''


def _child(tmp_path: Path, ignore: tuple[int, ...] = (), extra: str = '',
           cls: type[NodeProcess] = NodeProcess) -> NodeProcess:
    code = CHILD.format(ignore=tuple(int(s) for s in ignore), extra=extra)
    proc = cls('child', [sys.executable, '-c', code], tmp_path / 'child.log')
    proc.start(dict(os.environ))
    deadline = time.monotonic() + 20.0
    while 'ready' not in proc.log.read_text():
        assert proc.running(), proc.log.read_text()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    return proc


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill 0: look at its state.
    stat = Path(f'/proc/{pid}/stat').read_text()
    return stat.rsplit(')', 1)[1].split()[0] != 'Z'


def test_output_of_both_streams_goes_to_the_log(tmp_path: Path) -> None:
    proc = _child(tmp_path)
    assert proc.running()
    assert os.getpgid(proc.pid) == proc.pid  # the leader of its own group
    assert proc.stop(grace=5.0) == 0
    log = proc.log.read_text()
    assert 'ready' in log
    assert 'to stderr' in log


def test_sigint_is_enough_for_a_well_behaved_process(tmp_path: Path) -> None:
    proc = _child(tmp_path)
    assert proc.stop(grace=5.0) == 0
    assert not proc.forced
    assert proc.poll() == 0
    assert not proc.running()


def test_sigterm_follows_when_sigint_is_ignored(tmp_path: Path) -> None:
    proc = _child(tmp_path, ignore=(signal.SIGINT,))
    t0 = time.monotonic()
    assert proc.stop(grace=0.3, escalate=5.0) == -signal.SIGTERM
    assert proc.forced
    assert time.monotonic() - t0 < 4.0  # SIGTERM ended it at once


def test_sigkill_ends_a_process_that_ignores_both(tmp_path: Path) -> None:
    proc = _child(tmp_path, ignore=(signal.SIGINT, signal.SIGTERM))
    assert proc.stop(grace=0.3, escalate=0.3) == -signal.SIGKILL
    assert proc.forced


def test_a_stop_leaves_nothing_of_the_group(tmp_path: Path) -> None:
    proc = _child(tmp_path, extra=GRANDCHILD)
    (line,) = [x for x in proc.log.read_text().splitlines() if x.startswith('grandchild')]
    grandchild = int(line.split()[1])
    assert _alive(grandchild)
    assert proc.stop(grace=5.0) == 0
    deadline = time.monotonic() + 5.0
    while _alive(grandchild) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(grandchild)


def test_first_signal_can_be_sigterm(tmp_path: Path) -> None:
    proc = _child(tmp_path, ignore=(signal.SIGINT,))
    assert proc.stop(signal.SIGTERM, grace=5.0) == -signal.SIGTERM
    assert not proc.forced


def test_a_process_never_started() -> None:
    proc = NodeProcess('idle', ['true'], Path('/nonexistent/idle.log'))
    assert not proc.started
    assert proc.poll() is None
    assert not proc.running()
    assert proc.stop() == 0
    assert proc.kill() is None
    with pytest.raises(RuntimeError, match='idle has not been started'):
        _ = proc.pid


def test_harness_counts_a_forced_stop_as_unclean(tmp_path: Path) -> None:
    """A process that exits 0 only after escalation does not pass as a clean exit."""
    proc = _child(tmp_path, ignore=(signal.SIGINT,),
                  extra='signal.signal(signal.SIGTERM, lambda *a: sys.exit(0))', cls=Proc)
    assert proc.stop(grace=0.3, escalate=5.0) == -9
    assert proc.returncode == 0  # what it really exited with
