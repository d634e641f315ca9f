"""Stop signals to a running launcher (real processes): every node gone, the bag closed."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from tests.ros_harness import CONFIG, Proc, children_of, cmdline, launcher_argv, processes

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.mark.parametrize(('signals', 'domain'), [
    ((signal.SIGTERM,), 45), ((signal.SIGHUP,), 46), ((signal.SIGINT, signal.SIGINT), 47)])
def test_stop_signal_stops_every_node_and_closes_the_bag(
        tmp_path: Path, kernels: None, signals: tuple[int, ...], domain: int) -> None:
    """SIGTERM, SIGHUP or a double Ctrl-C: exit 128 + signal, no node left, a bag rosbags opens."""
    bag = tmp_path / 'bag'
    launcher = Proc('launcher', launcher_argv('--config', str(CONFIG), '--duration', '60',
                                              '--bag', str(bag), '--domain-id', str(domain)),
                    tmp_path / 'launcher.log')
    with processes([launcher], domain):
        launcher.wait_for_output('running for', 40.0)
        time.sleep(1.0)
        kids = children_of(launcher.pid)
        assert len(kids) == 5, [cmdline(k) for k in kids]
        for sig in signals:
            os.kill(launcher.pid, sig)  # the launcher alone, as a terminal or systemd does
            time.sleep(0.2)
        code = launcher.wait(40.0)
        out = launcher.output()
        left = [cmdline(k) for k in kids if cmdline(k)]
    assert code == 128 + signals[0], out
    assert 'Traceback' not in out, out
    assert not left, f'nodes outlived the launcher: {left}'
    assert (bag / 'metadata.yaml').exists(), out
    assert_bag_closed_with_run_data(bag)


def assert_bag_closed_with_run_data(bag: Path) -> None:
    """The metadata agrees with the content and both sides' states were recorded.

    How many samples the run produced before the signal depends on the host's load (954 in
    one second on a loaded CI machine), so the check is on consistency, not on a count.
    """
    with Reader(bag) as reader:
        assert len(list(reader.messages())) == reader.message_count
        counts = {c.topic: c.msgcount for c in reader.connections}
    for topic in ('/master/joint_states', '/slave/joint_states'):
        assert counts.get(topic, 0) > 0, counts


def test_killed_recorder_bag_is_rebuilt_by_the_launcher(tmp_path: Path, kernels: None) -> None:
    """SIGKILL of the recorder mid-run: exit 3 naming it, and a bag rosbags opens all the same."""
    domain, bag = 54, tmp_path / 'bag'
    launcher = Proc('launcher', launcher_argv('--config', str(CONFIG), '--duration', '60',
                                              '--bag', str(bag), '--domain-id', str(domain)),
                    tmp_path / 'launcher.log')
    with processes([launcher], domain):
        launcher.wait_for_output('running for', 40.0)
        time.sleep(3.0)
        kids = children_of(launcher.pid)
        (recorder,) = [k for k in kids if 'teleop_recorder.recorder' in cmdline(k)]
        os.kill(recorder, signal.SIGKILL)
        code = launcher.wait(40.0)
        out = launcher.output()
    assert code == 3, out
    assert "node 'recorder' died" in out
    assert 'rebuilt' in out
    assert_bag_closed_with_run_data(bag)
