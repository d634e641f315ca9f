"""The bag recorder: the run's topics into a rosbag2 bag (MCAP, metadata version 9).

Messages are stored as the serialized bytes received (rclpy raw subscriptions), with the time
DDS received them as the bag timestamp: no decode/encode trip. They are taken in batches at
``take_rate`` (:mod:`teleop_runtime.inbox`) rather than one executor callback each, so several
kHz fit in a fraction of a core; the reader history (``qos.depth``) holds them in between. A
writer thread at normal scheduling writes them to the bag. Every connection carries the QoS
profile the topics are published with. When the node shuts down (SIGINT and SIGTERM both trigger
it) what has arrived is taken a last time, then the bag is closed (chunk index and
``metadata.yaml`` written), so nothing already received is lost.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import time
from collections import deque
from collections.abc import Sequence
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from teleop_core import crash_safe_bag
from teleop_core.bag import bag_qos
from teleop_core.topics import CUSTOM_START_NS
from teleop_runtime.errors import NodeConfigError
from teleop_runtime.inbox import Inbox, Tap
from teleop_runtime.node_log import log
from teleop_runtime.node_schema import RecorderParams
from teleop_runtime.parameters import StartTime, declare_params
from teleop_runtime.qos import make_qos
from teleop_runtime.run_stats import CpuClock, write_stats
from teleop_runtime.runner import NodeThread, RCLError, run_node

__all__ = ['RecorderNode', 'main']


def _bag_qos(profile: QoSProfile) -> Qos:
    """The subscription profile, described the way rosbags stores it."""
    qos: Qos = bag_qos(reliable=profile.reliability == ReliabilityPolicy.RELIABLE,
                       depth=int(profile.depth),
                       transient_local=profile.durability == DurabilityPolicy.TRANSIENT_LOCAL)
    return qos


def _check(p: RecorderParams) -> None:
    """Refuse parameters that each pass their spec but do not make a recording together.

    :raises NodeConfigError: no bag name, an existing bag, or topics and types that do not pair.
    """
    if not p.bag:
        raise NodeConfigError("parameter 'bag' must name the directory of the new bag")
    if len(p.topics) != len(p.types):
        raise NodeConfigError(f"parameters 'topics' ({len(p.topics)}) and 'types' "
                              f'({len(p.types)}) must have the same length')
    if Path(p.bag).exists():
        raise NodeConfigError(f"parameter 'bag' = {p.bag!r}: exists already, not overwriting")


def _msg_class(name: str) -> type:
    """The message class of a ``types`` entry ``'pkg/msg/Type'``.

    :raises NodeConfigError: not of that form, or no such message type is installed.
    """
    try:
        pkg, kind, typ = name.split('/')
        cls = getattr(importlib.import_module(f'{pkg}.{kind}'), typ)
    except (ValueError, ImportError, AttributeError) as exc:
        raise NodeConfigError(f"parameter 'types': {name!r} is not an installed message type "
                              f"('pkg/msg/Type')") from exc
    if not isinstance(cls, type):
        raise NodeConfigError(f"parameter 'types': {name!r} is not a message type")
    return cls


_WRITE_PERIOD = 0.02
"""How often the writer thread looks for queued messages, s."""

class RecorderNode(Node):
    """Records the configured topics to a new MCAP bag."""

    def __init__(self, **kwargs: object):
        super().__init__('recorder', **kwargs)  # type: ignore[arg-type]
        self.params = p = declare_params(self, RecorderParams)
        self._cpu = CpuClock()
        _check(p)
        classes = [_msg_class(t) for t in p.types]  # before the bag exists, so none is left
        self.writer = self._open_bag(p)
        self._open = True
        # Recorded in the metadata at close, so that reports know the scenario window.
        self._start = StartTime(self, p.start_time_ns)
        self._inbox = Inbox(self, time.time_ns)
        self._taps = self._subscribe(p, classes)
        crash_safe_bag.flush(self.writer)  # schemas and channels on disk before any message
        self._start_recorded = False
        self._pending: deque[tuple[Connection, int, bytes]] = deque()
        self._writing = True
        self.threads = [NodeThread(self.context, self._write_queue, 'bag-writer')]
        self.threads[0].start()
        self.create_timer(1.0 / p.take_rate, self._take)
        log(self).info(f'recording {len(p.topics)} topics to {p.bag}')

    @staticmethod
    def _open_bag(p: RecorderParams) -> Writer:
        """A new MCAP bag at ``p.bag`` with the ``custom_data`` entries, open for writing.

        The entries are also in the MCAP file from its first bytes
        (:func:`teleop_core.crash_safe_bag.write_run_metadata`), so that a killed recorder
        loses neither the run configuration nor the gate's verdict.
        """
        writer = Writer(p.bag, version=9, storage_plugin=StoragePlugin.MCAP)
        custom = dict(e.partition('=')[::2] for e in p.custom_data if e)
        for key, value in custom.items():
            writer.set_custom_data(key, value)
        writer.open()
        crash_safe_bag.write_run_metadata(writer, custom)
        return writer

    def _subscribe(self, p: RecorderParams, classes: list[type]) -> list[tuple[Tap, Connection]]:
        """One batch-taken subscription and one bag connection per recorded topic."""
        qos = make_qos(p.qos)
        store = get_typestore(Stores.ROS2_JAZZY)
        out = []
        for topic, typ, cls in zip(p.topics, p.types, classes, strict=True):
            # Volatile for the channel's transient-local delay records too: a transient-local
            # reader here stalled the channel's deliveries for seconds (measured, Fast DDS of
            # the PyPI wheels; docs/impairments.md). The records of run-time changes arrive
            # live; the delays at start are in the bag's metadata.
            tap = self._inbox.subscribe(cls, topic, qos)
            conn = self.writer.add_connection(tap.topic, typ, typestore=store,
                                              offered_qos_profiles=[_bag_qos(qos)])
            out.append((tap, conn))
        return out

    @property
    def counts(self) -> dict[str, int]:
        """Messages taken so far, per topic."""
        return {tap.topic: tap.count for tap, _ in self._taps}

    def _take(self) -> None:
        """Queue every message that has arrived for the writer thread."""
        pending = self._pending
        for tap, conn in self._taps:
            while (got := tap.take()) is not None:
                pending.append((conn, got[1], got[0]))

    def _write_queue(self) -> None:
        """Write the queued messages to the bag, at normal scheduling (the writer thread).

        The MCAP writer now and then spends milliseconds on a chunk (measured: up to 12 ms, about
        once every 7000 messages). In a real-time thread that held a core against the channel's
        deliveries; here it only delays the bag, which the queue absorbs.
        """
        # This thread touches no DDS, so it can run below the real-time ones (pid 0: this
        # thread only).
        with contextlib.suppress(PermissionError):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        flushed = time.monotonic()
        # The queue is polled, not signalled: the take runs in the executor, where a signal can
        # interrupt it anywhere, and an interrupted Event.set() left its lock held (the writer,
        # then close(), waited for ever and the recorder was killed).
        while self._writing or self._pending:
            time.sleep(_WRITE_PERIOD)
            self._write_pending()
            if time.monotonic() - flushed >= crash_safe_bag.FLUSH_INTERVAL:
                self._flush()
                flushed = time.monotonic()

    def _flush(self) -> None:
        """Hand the bag to the OS (the start time too, once known): a SIGKILL loses less."""
        if self._start.is_set and not self._start_recorded:
            crash_safe_bag.write_run_metadata(self.writer, {CUSTOM_START_NS: str(self._start.ns)})
            self._start_recorded = True
        crash_safe_bag.flush(self.writer)

    def _write_pending(self) -> None:
        write = self.writer.write
        pending = self._pending
        while pending:
            conn, stamp, data = pending.popleft()
            write(conn, stamp, data)

    def close(self) -> None:
        """Close the bag (index and metadata written)."""
        if self._open:
            self._open = False
            try:
                self._take()
            except RCLError as exc:
                log(self).warning(f'last take before closing the bag failed: {exc}')
            self._writing = False
            self.threads[0].join()
            self._inbox.destroy()
            if self._start.is_set:
                self.writer.set_custom_data(CUSTOM_START_NS, str(self._start.ns))
            self.writer.close()
            counts = self.counts
            cpu = self._cpu.to_dict()
            write_stats(self.params.stats_file,
                        {'node': 'recorder', 'messages': counts, 'cpu': cpu})
            print(f'[recorder] {sum(counts.values())} messages on {len(counts)} topics, bag closed '
                  f"(cpu share {cpu['cpu_share']:.2f})", flush=True)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run teleop_recorder recorder``."""
    return run_node(RecorderNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
