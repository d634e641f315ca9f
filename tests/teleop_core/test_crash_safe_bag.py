"""Crash-safe bags: what a killed writer leaves, and the repair that rosbags then opens."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from teleop_core.bag import BagError, BagReader, bag_qos
from teleop_core.cli.report import main as report_main
from teleop_core.crash_safe_bag import flush, repair_bag, write_run_metadata
from teleop_core.topics import FLOAT64_ARRAY

STORE = get_typestore(Stores.ROS2_JAZZY)


def _message(i: int) -> bytes:
    msg = STORE.types[FLOAT64_ARRAY](layout=STORE.types['std_msgs/msg/MultiArrayLayout'](
        dim=[], data_offset=0), data=np.full(4, float(i)))
    return bytes(STORE.serialize_cdr(msg, FLOAT64_ARRAY))


def _killed_bag(tmp_path: Path, flushed: int, unflushed: int) -> Path:
    """A bag whose writer stopped dead after ``flushed`` + ``unflushed`` messages.

    The copy of the directory taken while the writer is still open is what a SIGKILL leaves:
    what was handed to the OS, nothing of what the process still held.
    """
    live, dead = tmp_path / 'live', tmp_path / 'bag'
    writer = Writer(live, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_custom_data('teleop.certified', 'false')
    writer.open()
    write_run_metadata(writer, {'teleop.certified': 'false', 'teleop.warning': 'FORCED RUN'})
    conns = [writer.add_connection(t, FLOAT64_ARRAY, typestore=STORE,
                                   offered_qos_profiles=[bag_qos(depth=7)])
             for t in ('/a', '/b', '/never')]
    flush(writer)
    for i in range(flushed):
        writer.write(conns[i % 2], 1_000 + i, _message(i))
    flush(writer)
    write_run_metadata(writer, {'teleop.start_ns': '1000'})
    for i in range(unflushed):
        writer.write(conns[0], 10_000 + i, _message(i))
    shutil.copytree(live, dead)
    (dead / 'teleop_run.json').write_text('{}')
    writer.close()
    return dead


def test_killed_bag_loses_only_what_followed_the_last_flush(tmp_path: Path) -> None:
    bag = _killed_bag(tmp_path, flushed=500, unflushed=300)
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(Exception):  # noqa: B017, PT011 -- whatever rosbags raises: it cannot
        Reader(bag).open()
    # The run configuration is in the file from its start.
    with BagReader(bag) as reader:
        info = reader.info()
    assert info.custom['teleop.warning'] == 'FORCED RUN'
    result = repair_bag(bag)
    assert result.messages == 500
    assert result.custom == {'teleop.certified': 'false', 'teleop.warning': 'FORCED RUN',
                             'teleop.start_ns': '1000'}
    with Reader(bag) as reader:
        assert reader.message_count == 500
        assert {c.topic for c in reader.connections} == {'/a', '/b', '/never'}
        assert {c.ext.offered_qos_profiles[0].depth for c in reader.connections} == {7}
        data = [STORE.deserialize_cdr(raw, c.msgtype).data[0]
                for c, _, raw in reader.messages()]
    assert sorted(data) == [float(i) for i in range(500)]
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['custom_data']['teleop.warning'] == 'FORCED RUN'
    assert (bag / 'teleop_run.json').exists()
    assert not bag.with_name('bag.damaged').exists()


def test_repair_refuses_a_complete_bag(tmp_path: Path) -> None:
    bag = _killed_bag(tmp_path, flushed=10, unflushed=0)
    repair_bag(bag)
    with pytest.raises(BagError, match='nothing to repair'):
        repair_bag(bag)


def test_report_repair_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = _killed_bag(tmp_path, flushed=40, unflushed=5)
    assert report_main(['repair', str(bag)]) == 0
    assert 'repaired' in capsys.readouterr().out
    assert report_main(['repair', str(tmp_path / 'nothing')]) == 2


def test_ros2_bag_style_reader_sees_no_extra_metadata_record(tmp_path: Path) -> None:
    """The early records do not disturb rosbags' reader of a bag closed normally."""
    live = tmp_path / 'ok'
    writer = Writer(live, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    write_run_metadata(writer, {'k': 'v'})
    conn = writer.add_connection('/a', FLOAT64_ARRAY, typestore=STORE)
    flush(writer)
    writer.write(conn, 5, _message(1))
    flush(writer)
    writer.write(conn, 6, _message(2))
    writer.close()
    with Reader(live) as reader:
        assert reader.message_count == 2
        assert len(list(reader.messages())) == 2
    out = subprocess.run([sys.executable, '-m', 'teleop_core.cli.report', 'info', str(live)],
                         capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
