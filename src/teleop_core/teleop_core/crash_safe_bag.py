"""Bags that survive a killed recorder: run metadata from the start, bounded loss, repair.

rosbags' MCAP writer keeps the current chunk (up to 1 MiB of messages) in memory, writes the
schemas and channels inside the first chunk, and writes custom_data only at close (metadata
record ``rosbag2`` and ``metadata.yaml``). A recorder killed with SIGKILL would so lose the run
configuration, the certificate and the warning of a forced run, and up to a chunk of messages.
Here:

* :func:`write_run_metadata` writes the run's ``custom_data`` as an MCAP metadata record
  (:data:`RUN_METADATA`) at the top level of the file, when the bag opens (MCAP allows metadata
  records anywhere in the data section; rosbags and ``ros2 bag`` read only the ``rosbag2``
  one and skip the others, ``mcap info`` lists them);
* :func:`flush` closes the pending chunk and hands it to the OS: the recorder calls it once the
  connections are added and then every :data:`FLUSH_INTERVAL`, which bounds what a SIGKILL can
  lose to the messages of the last interval (the OS keeps what was written; only a power loss
  would need an fsync);
* :func:`repair_bag` rewrites a bag without ``metadata.yaml`` or MCAP summary from its records
  (:class:`teleop_core.bag.McapScan`) into a complete rosbag2 bag (MCAP summary and
  ``metadata.yaml`` version 9, as the recorder writes them), so that rosbags and ``ros2 bag``
  open it.

The first two reach into rosbags' MCAP writer (``Writer.storage``: ``bio``, ``chunk``,
``close_chunk``), which has no public way to do either; :class:`BagError` says so if a rosbags
version lacks them.
"""

from __future__ import annotations

import shutil
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from teleop_core.bag import RUN_METADATA, BagError, McapScan, bag_qos

__all__ = ['FLUSH_INTERVAL', 'RUN_METADATA', 'RepairResult', 'flush', 'repair_bag',
           'write_run_metadata']

FLUSH_INTERVAL = 1.0
"""s between two flushes of the recorder's bag: the most a SIGKILL of the recorder loses."""

_OP_METADATA = 0x0C


def _storage(writer: Any) -> Any:
    storage = getattr(writer, 'storage', None)
    if not all(hasattr(storage, a) for a in ('bio', 'chunk', 'close_chunk')):
        raise BagError('this rosbags version has no MCAP writer internals to write metadata '
                       'records and flush chunks with (written for rosbags 0.11)')
    return storage


def _string(text: str) -> bytes:
    data = text.encode('utf-8')
    return struct.pack('<I', len(data)) + data


def write_run_metadata(writer: Any, entries: Mapping[str, str]) -> None:
    """Write ``entries`` as a :data:`RUN_METADATA` record into the open MCAP ``writer``, at once.

    A record of the same name written later adds to (and overrides) the entries of the earlier.
    """
    pairs = b''.join(_string(k) + _string(v) for k, v in entries.items())
    body = _string(RUN_METADATA) + struct.pack('<I', len(pairs)) + pairs
    bio = _storage(writer).bio
    bio.write(struct.pack('<BQ', _OP_METADATA, len(body)) + body)
    bio.flush()


def flush(writer: Any) -> None:
    """Close the writer's pending chunk (if it holds anything) and hand the file to the OS."""
    storage = _storage(writer)
    chunk = storage.chunk
    if chunk.bio.tell():
        if chunk.message_start_time > chunk.message_end_time:
            # Only schemas and channels, no message: an empty time range, not an inverted one.
            chunk.message_start_time = chunk.message_end_time = 0
        storage.close_chunk()
    storage.bio.flush()


@dataclass(frozen=True)
class RepairResult:
    """What :func:`repair_bag` did."""

    path: Path
    messages: int
    topics: int
    custom: dict[str, str]
    damage: str | None
    """Why the scan of the original stopped early (a record cut off), if it did."""


def _mcap_of(path: Path) -> Path:
    mcaps = sorted(path.glob('*.mcap'))
    if not path.is_dir() or len(mcaps) != 1:
        raise BagError(f'{path} is not a bag directory with one MCAP file')
    return mcaps[0]


def repair_bag(path: str | Path) -> RepairResult:
    """Rebuild the bag directory ``path`` from its MCAP records (its recorder was killed).

    The original is moved to ``<path>.damaged`` and removed once the rebuilt bag, with every
    message that could be read from it, is closed. Other files of the directory
    (``teleop_run.json``) are kept.

    :raises BagError: not a bag directory with one MCAP file, the bag is complete already, or
        it holds no readable connection.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    mcap = _mcap_of(path)
    if (path / 'metadata.yaml').exists():
        raise BagError(f'{path} has its metadata.yaml already; nothing to repair')
    damaged = path.with_name(path.name + '.damaged')
    if damaged.exists():
        raise BagError(f'{damaged} exists already (an earlier repair?); move it away first')
    path.rename(damaged)
    scan = McapScan(damaged / mcap.name)
    store = get_typestore(Stores.ROS2_JAZZY)
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    count, conns = 0, {}

    def connection(cid: int) -> Any:
        topic, msgtype = scan.channels[cid]
        if topic not in conns:
            qos = parse_qos(scan.channel_qos.get(cid, '')) or [bag_qos()]
            conns[topic] = writer.add_connection(topic, msgtype, typestore=store,
                                                 offered_qos_profiles=qos)
        return conns[topic]

    writer.open()
    try:
        for topic, _msgtype, ns, raw in scan.messages():
            cid = next(c for c, (t, _) in scan.channels.items() if t == topic)
            writer.write(connection(cid), ns, raw)
            count += 1
        for cid in scan.channels:  # topics that got no message are still listed
            connection(cid)
        custom = scan.metadata.get(RUN_METADATA, {})
        for key, value in custom.items():
            writer.set_custom_data(key, value)
    finally:
        writer.close()
    for extra in damaged.iterdir():
        if extra.suffix != '.mcap':
            shutil.copy2(extra, path / extra.name)
    shutil.rmtree(damaged)
    return RepairResult(path, count, len(conns), dict(custom), scan.stopped)
