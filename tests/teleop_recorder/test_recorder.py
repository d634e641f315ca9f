"""The recorder: raw bytes into an MCAP bag that is complete after SIGINT or SIGTERM."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
import yaml
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from teleop_core.bag import BagReader, stamp_ns
from teleop_runtime.cdr import JointStateCodec, decode_joint_state
from tests.ros_harness import Proc, node_argv, probe, processes

pytestmark = pytest.mark.ros


@pytest.mark.parametrize(('sig', 'domain'), [(signal.SIGINT, 48), (signal.SIGTERM, 50)])
def test_bag_is_closed_cleanly_and_complete(tmp_path: Path, sig: int, domain: int) -> None:
    """Every message received before the signal is in the bag, which opens with rosbags."""
    bag = tmp_path / 'bag'
    rec = Proc('recorder', node_argv('teleop_recorder.recorder', f'bag:={bag}',
                                     'custom_data:=["run=test"]', config=None),
               tmp_path / 'rec.log')
    codec = JointStateCodec(['a', 'b'])
    n = 500
    with probe(domain) as pr, processes([rec], domain):
        js = pr.publisher('/master/joint_states', JointState)
        cs = pr.publisher('/slave/controller_state', Float64MultiArray)
        pr.wait_for_subscribers([js, cs], 20.0, 'the recorder subscribing')
        for i in range(n):
            js.publish(codec.encode(1_000_000 * (i + 1), float(i), 0.0, 0.0, 0.0, 0.0, 0.0))
            if i % 10 == 0:
                cs.publish(Float64MultiArray(data=[float(i)]))
            time.sleep(0.001)
        time.sleep(1.0)  # let the last samples arrive before the signal
        rec.send(sig)
        code = rec.wait(15.0)
    assert code == 0, rec.output()
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        conns = [c for c in reader.connections if c.topic == '/master/joint_states']
        stamps = [decode_joint_state(bytes(raw))[0] for _, _, raw in reader.messages(conns)]
    assert counts['/master/joint_states'] == n
    assert counts['/slave/controller_state'] == n // 10
    assert stamps == [1_000_000 * (i + 1) for i in range(n)]
    # The report tools read the recorder's bag back with identical values.
    with BagReader(bag) as reader:
        got = [(stamp_ns(m), list(m.position), list(m.velocity), list(m.effort))
               for _, _, m in reader.messages(['master/joint_states'])]
        ctrl = [list(m.data) for _, _, m in reader.messages(['slave/controller_state'])]
    assert got == [(1_000_000 * (i + 1), [float(i), 0.0], [0.0, 0.0], [0.0, 0.0])
                   for i in range(n)]
    assert ctrl == [[float(i)] for i in range(0, n, 10)]
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['custom_data']['run'] == 'test'
    assert int(meta['custom_data']['teleop.start_ns']) > 0  # start_time_ns 0: the node's start
    for topic in meta['topics_with_message_count']:
        qos = topic['topic_metadata']['offered_qos_profiles']
        assert qos
        assert qos[0]['reliability'] == 'reliable'


@pytest.mark.parametrize(('params', 'name'), [
    (['topics:=["/a"]', 'types:=["no_such_pkg/msg/Nope"]'], 'types'),
    (['topics:=["/a", "/b"]', 'types:=["sensor_msgs/msg/JointState"]'], 'topics'),
])
def test_a_bad_recording_setup_is_refused_before_the_bag_exists(
        tmp_path: Path, params: list[str], name: str) -> None:
    """Exit code 2 with a message naming the parameter, and no bag directory left behind."""
    bag = tmp_path / 'bag'
    rec = Proc('recorder', node_argv('teleop_recorder.recorder', f'bag:={bag}', *params,
                                     config=None), tmp_path / 'rec.log')
    with processes([rec], 58):
        code = rec.wait(30.0)
    assert code == 2, rec.output()
    assert f"'{name}'" in rec.output()
    assert not bag.exists()


def _published_then_killed(tmp_path: Path, domain: int, n: int, settle: float) -> tuple[Path, str]:
    """Publish ``n`` joint states at about 1 kHz, wait ``settle`` s, SIGKILL the recorder."""
    bag = tmp_path / 'bag'
    rec = Proc('recorder', node_argv('teleop_recorder.recorder', f'bag:={bag}',
                                     'custom_data:=["run=killed"]', config=None),
               tmp_path / 'rec.log')
    codec = JointStateCodec(['a', 'b'])
    with probe(domain) as pr, processes([rec], domain):
        js = pr.publisher('/master/joint_states', JointState)
        pr.wait_for_subscribers([js], 20.0, 'the recorder subscribing')
        for i in range(n):
            js.publish(codec.encode(1_000_000 * (i + 1), float(i), 0.0, 0.0, 0.0, 0.0, 0.0))
            time.sleep(0.001)
        time.sleep(settle)
        rec.kill()
    return bag, rec.output()


def _repaired_stamps(bag: Path) -> list[int]:
    """Repair the bag with teleop-report, then read it back with rosbags."""
    from teleop_core.cli.report import main as report_main

    assert not (bag / 'metadata.yaml').exists()
    assert report_main(['repair', str(bag)]) == 0
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['custom_data']['run'] == 'killed'  # written when the bag opened
    assert int(meta['custom_data']['teleop.start_ns']) > 0
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == '/master/joint_states']
        return [decode_joint_state(bytes(raw))[0] for _, _, raw in reader.messages(conns)]


def test_sigkilled_recorder_bag_is_repaired_and_lost_nothing_older_than_a_flush(
        tmp_path: Path) -> None:
    """A recorder killed 1.5 s after the last sample: the repaired bag holds every sample."""
    n = 2000
    bag, out = _published_then_killed(tmp_path, 52, n, settle=1.5)
    assert _repaired_stamps(bag) == [1_000_000 * (i + 1) for i in range(n)], out


def test_sigkill_mid_stream_loses_at_most_the_last_flush_interval(tmp_path: Path) -> None:
    """Killed right after the last sample: only the newest ~FLUSH_INTERVAL s are lost."""
    from teleop_core.crash_safe_bag import FLUSH_INTERVAL

    n = 3000
    bag, out = _published_then_killed(tmp_path, 53, n, settle=0.0)
    stamps = _repaired_stamps(bag)
    assert stamps == [1_000_000 * (i + 1) for i in range(len(stamps))], out  # a prefix
    lost = n - len(stamps)
    print(f'SIGKILL mid-stream at ~1 kHz: lost {lost} of {n} samples')
    # What was sent in the last flush interval, plus a take period and the publishing jitter.
    assert lost <= (FLUSH_INTERVAL + 0.3) * 1000
