"""rosbag2 bags of a run, written and read with ``rosbags`` (no rclpy, no ros2 bag).

* :func:`write_sim_bag` stores an offline run with the same topics, types and stamps as a
  distributed run (:data:`teleop_core.topics.RUN_TOPICS`): each side's ``joint_states`` at the
  publish rate, the other side's sample on ``remote_state`` at stamp + T (the bag time is the
  delivery time, as a recorder next to the receiver sees it), ``controller_state`` at 50 Hz and
  the operator force at 100 Hz. Stamps count from t = 0 of the scenario.
* :class:`BagReader` streams a bag message by message (memory does not grow with its length). A
  truncated or corrupted bag raises :class:`BagReadError` after everything readable has been
  yielded, so callers can report what was there and still fail loudly.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from teleop_core.errors import TeleopError
from teleop_core.topics import (
    CONTROLLER_STATE_FIELDS,
    CONTROLLER_STATE_RATE,
    FLOAT64_ARRAY,
    JOINT_STATE,
    OPERATOR_FORCE_RATE,
    RUN_TOPICS,
    WRENCH_STAMPED,
    joint_names,
)

if TYPE_CHECKING:  # the simulator loads numba; reading and writing bags does not need it
    from teleop_core.sim import SideLog, SimResult

__all__ = ['RUN_METADATA', 'BagError', 'BagInfo', 'BagReadError', 'BagReader', 'McapScan',
           'TopicSummary', 'bag_qos', 'new_bag_path', 'stamp_ns', 'write_sim_bag']


class BagError(TeleopError):
    """A bag cannot be written, or cannot be opened at all."""


class BagReadError(BagError):
    """A bag was opened but could not be read to its end (truncated or corrupted)."""


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def bag_qos(*, reliable: bool = True, depth: int = 1000, transient_local: bool = False) -> Any:
    """A keep-last QoS profile as rosbags stores it in ``offered_qos_profiles``.

    Volatile unless ``transient_local`` (the channel's delay records).
    """
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )
    never = QosTime(sec=9223372036, nsec=854775807)
    return Qos(history=QosHistory.KEEP_LAST, depth=depth,
               reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               durability=(QosDurability.TRANSIENT_LOCAL if transient_local
                           else QosDurability.VOLATILE), deadline=never, lifespan=never,
               liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=never,
               avoid_ros_namespace_conventions=False)


class _Msgs:
    """Builders of the run's messages from one typestore."""

    def __init__(self) -> None:
        self.ts = _typestore()
        t = self.ts.types
        self.time, self.header = t['builtin_interfaces/msg/Time'], t['std_msgs/msg/Header']
        self.joint_state, self.array = t[JOINT_STATE], t[FLOAT64_ARRAY]
        self.layout = t['std_msgs/msg/MultiArrayLayout']
        self.dim = t['std_msgs/msg/MultiArrayDimension']
        self.wrench_stamped, self.wrench = t[WRENCH_STAMPED], t['geometry_msgs/msg/Wrench']
        self.vector = t['geometry_msgs/msg/Vector3']

    def stamp(self, ns: int, frame: str = '') -> Any:
        return self.header(stamp=self.time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                           frame_id=frame)

    def joint(self, side: str, ns: int, row: np.ndarray) -> bytes:
        msg = self.joint_state(header=self.stamp(ns), name=joint_names(side),
                               position=row[1:3].copy(), velocity=row[3:5].copy(),
                               effort=row[5:7].copy())
        return bytes(self.ts.serialize_cdr(msg, JOINT_STATE))

    def controller(self, row: np.ndarray) -> bytes:
        # LOG_COLUMNS -> CONTROLLER_STATE_FIELDS
        values = np.array([row[0], row[7], row[8], row[9], row[10], row[11], row[12], row[13],
                           row[5], row[6], row[14], 0.0])  # mode: the offline run always tracks
        n = len(CONTROLLER_STATE_FIELDS)
        layout = self.layout(dim=[self.dim(label=','.join(CONTROLLER_STATE_FIELDS), size=n,
                                           stride=n)], data_offset=0)
        return bytes(self.ts.serialize_cdr(self.array(layout=layout, data=values), FLOAT64_ARRAY))

    def force(self, ns: int, fx: float) -> bytes:
        zero = self.vector(x=0.0, y=0.0, z=0.0)
        msg = self.wrench_stamped(header=self.stamp(ns, 'master_base'),
                                  wrench=self.wrench(force=self.vector(x=fx, y=0.0, z=0.0),
                                                     torque=zero))
        return bytes(self.ts.serialize_cdr(msg, WRENCH_STAMPED))


def new_bag_path(path: str | Path) -> Path:
    """``path`` as a Path for a new bag; a bag is never written over an existing path.

    :raises BagError: the path exists.
    """
    out = Path(path)
    if out.exists():
        raise BagError(f'{out} exists already, not overwriting; pick a new --bag directory')
    return out


def write_sim_bag(result: SimResult, path: str | Path, *,
                  custom: Mapping[str, str] | None = None) -> Path:
    """Write an offline run to a new MCAP bag at ``path`` (a directory that must not exist).

    :raises BagError: the path exists, or the bag cannot be written.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

    out = new_bag_path(path)
    cfg = result.config
    build = _Msgs()
    from teleop_core.sim import release_plan

    n_pub = len(result.master.data)
    plans = {'slave': release_plan(cfg, 0, n_pub), 'master': release_plan(cfg, 1, n_pub)}
    end_ns = round(cfg.duration * 1e9)
    logs: dict[str, SideLog] = {'master': result.master, 'slave': result.slave}
    ctrl_every = max(1, round(cfg.publish_rate / CONTROLLER_STATE_RATE))
    force_every = max(1, round(cfg.publish_rate / OPERATOR_FORCE_RATE))
    events: list[tuple[int, int, str, bytes]] = []  # (bag time, order, topic, data)
    for side, log in logs.items():
        other = 'slave' if side == 'master' else 'master'
        for i, row in enumerate(log.data):
            ns = round(row[0] * 1e9)
            data = build.joint(side, ns, row)
            events.append((ns, 0, f'{side}/joint_states', data))
            plan, delay_ns = plans[other]
            due = int(plan[i]) if plan.size else ns + delay_ns  # -1: lost, or overtaken
            if 0 <= due <= end_ns:
                events.append((due, 1, f'{other}/remote_state', data))
            if i % ctrl_every == 0:
                events.append((ns, 2, f'{side}/controller_state', build.controller(row)))
            if side == 'master' and i % force_every == 0:
                events.append((ns, 3, 'master/operator_force', build.force(ns, float(row[15]))))
    events.sort(key=lambda e: (e[0], e[1]))
    try:
        writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
    except (WriterError, OSError) as exc:
        raise BagError(f'cannot create bag {out}: {exc}') from exc
    try:
        # Fully qualified names, as a recorder in the root namespace stores them.
        conns = {topic: writer.add_connection('/' + topic, msgtype, typestore=build.ts,
                                              offered_qos_profiles=[bag_qos()])
                 for topic, msgtype in RUN_TOPICS.items()}
        for key, value in (custom or {}).items():
            writer.set_custom_data(key, value)
        for ns, _, topic, data in events:
            writer.write(conns[topic], ns, data)
    finally:
        writer.close()
    return out


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag, as ``ros2 bag info`` lists it."""

    name: str
    msgtype: str
    count: int
    rate_hz: float | None


@dataclass(frozen=True)
class BagInfo:
    """What ``ros2 bag info`` shows, plus the run's custom metadata."""

    path: str
    storage: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: tuple[TopicSummary, ...]
    custom: Mapping[str, str]

    @property
    def duration_s(self) -> float:
        """Bag time span, s."""
        return (self.end_ns - self.start_ns) * 1e-9

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready view."""
        return {'path': self.path, 'storage': self.storage, 'start_ns': self.start_ns,
                'end_ns': self.end_ns, 'duration_s': self.duration_s,
                'message_count': self.message_count,
                'topics': [t.__dict__ for t in self.topics], 'custom': dict(self.custom)}


RUN_METADATA = 'teleop_run'
"""Name of the MCAP metadata records that hold the run's custom_data entries from the start
(:mod:`teleop_core.crash_safe_bag`)."""

_MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_METADATA = 0x03, 0x04, 0x05, 0x06, 0x0C


class McapScan:
    """Record-by-record reader of an MCAP file that tolerates a missing or damaged end.

    rosbags needs the summary at the end of the file; a recorder killed hard, a full disk or a
    copy cut short leave none. This scanner walks the records from the start, descends into
    uncompressed chunks, and stops at the first record that is cut off or malformed, remembering
    why (``stopped``), so that everything before the damage can still be read.
    """

    def __init__(self, path: Path):
        self.path = path
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, tuple[str, str]] = {}  # id -> (topic, msgtype)
        self.channel_qos: dict[int, str] = {}
        """id -> the channel's ``offered_qos_profiles`` (rosbag2's YAML text)."""
        self.metadata: dict[str, dict[str, str]] = {}
        """Metadata records met so far: name -> entries (a later one of a name adds to it)."""
        self.stopped: str | None = None

    @staticmethod
    def _string(buf: bytes, pos: int) -> tuple[str, int]:
        n = int.from_bytes(buf[pos:pos + 4], 'little')
        if pos + 4 + n > len(buf):
            raise ValueError('string runs past the end of its record')
        return buf[pos + 4:pos + 4 + n].decode('utf-8'), pos + 4 + n

    @classmethod
    def _map(cls, buf: bytes, pos: int) -> dict[str, str]:
        """An MCAP ``Map<string, string>`` at ``pos``."""
        end = pos + 4 + int.from_bytes(buf[pos:pos + 4], 'little')
        if end > len(buf):
            raise ValueError('map runs past the end of its record')
        pos, out = pos + 4, {}
        while pos < end:
            key, pos = cls._string(buf, pos)
            out[key], pos = cls._string(buf, pos)
        return out

    def _records(self, buf: bytes, pos: int, where: str) -> Iterator[tuple[int, bytes]]:
        while pos < len(buf):
            if pos + 9 > len(buf):
                self.stopped = f'{where}: record header cut off at byte {pos}'
                return
            op = buf[pos]
            size = int.from_bytes(buf[pos + 1:pos + 9], 'little')
            body = buf[pos + 9:pos + 9 + size]
            if len(body) < size and op != _OP_CHUNK:
                self.stopped = f'{where}: record 0x{op:02x} at byte {pos} cut off'
                return
            yield op, body
            pos += 9 + size

    def messages(self) -> Iterator[tuple[str, str, int, bytes]]:
        """Yield ``(topic, msgtype, log_time_ns, cdr_bytes)`` until the end or the damage."""
        import struct

        data = self.path.read_bytes()
        if not data.startswith(_MCAP_MAGIC):
            self.stopped = 'not an MCAP file (bad magic)'
            return
        try:
            for op, body in self._records(data, len(_MCAP_MAGIC), 'file'):
                if op == _OP_CHUNK:
                    comp, pos = self._string(body, 28)
                    if comp:
                        self.stopped = f'chunk compressed with {comp!r}: not supported here'
                        return
                    n = int.from_bytes(body[pos:pos + 8], 'little')
                    inner = body[pos + 8:pos + 8 + n]
                    yield from self._chunk(inner, struct)
                    if self.stopped:
                        return
                    if len(inner) < n:
                        self.stopped = 'last chunk cut off'
                        return
                else:
                    yield from self._chunk(bytes([op]) + len(body).to_bytes(8, 'little') + body,
                                           struct)
        except (ValueError, UnicodeDecodeError, struct.error) as exc:
            self.stopped = f'malformed record: {exc}'

    def _chunk(self, buf: bytes, struct: Any) -> Iterator[tuple[str, str, int, bytes]]:
        for op, body in self._records(buf, 0, 'chunk'):
            if op == _OP_SCHEMA:
                sid = int.from_bytes(body[0:2], 'little')
                name, _ = self._string(body, 2)
                self.schemas[sid] = name
            elif op == _OP_CHANNEL:
                cid, sid = struct.unpack_from('<HH', body, 0)
                topic, pos = self._string(body, 4)
                _encoding, pos = self._string(body, pos)
                self.channels[cid] = (topic, self.schemas.get(sid, ''))
                self.channel_qos[cid] = self._map(body, pos).get('offered_qos_profiles', '')
            elif op == _OP_METADATA:
                name, pos = self._string(body, 0)
                self.metadata.setdefault(name, {}).update(self._map(body, pos))
            elif op == _OP_MESSAGE:
                cid, _seq, log_time = struct.unpack_from('<HIQ', body, 0)
                if cid not in self.channels:
                    raise ValueError(f'message on unknown channel {cid}')
                topic, msgtype = self.channels[cid]
                yield topic, msgtype, int(log_time), body[22:]


class BagReader:
    """Stream a rosbag2 bag (directory with metadata.yaml, or a bare .mcap file).

    When rosbags cannot open the bag because its index or end is damaged (a recorder killed
    hard, a copy cut short), the MCAP file is read record by record instead
    (:class:`McapScan`); ``damaged`` then says why, and :meth:`messages` raises
    :class:`BagReadError` after the last readable message.

    :raises BagError: the path does not exist or holds no bag at all.
    """

    def __init__(self, path: str | Path):
        from rosbags.rosbag2 import Reader, ReaderError

        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f'no bag at {self.path}')
        self.damaged: str | None = None
        self._reader: Any = None
        self._ts = _typestore()
        mcaps = sorted(self.path.glob('*.mcap')) if self.path.is_dir() else [self.path]
        target = self.path
        if self.path.is_dir() and not (self.path / 'metadata.yaml').exists():
            self.damaged = 'metadata.yaml is missing'
            target = mcaps[0] if mcaps else self.path
        try:
            self._reader = Reader(target)
            self._reader.open()
        except (ReaderError, OSError, ValueError, KeyError, OverflowError) as exc:
            self._reader = None
            if not mcaps or mcaps[0].suffix != '.mcap':
                raise BagError(f'cannot open bag {self.path}: {exc}') from exc
            self.damaged = f'cannot open it normally ({exc}); reading record by record'
            self._mcap = mcaps[0]

    def close(self) -> None:
        """Close the underlying reader."""
        if self._reader is not None:
            self._reader.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _custom(self) -> dict[str, str]:
        meta = getattr(getattr(self._reader, 'storage', None), 'metadata', None)
        if meta is not None:
            return dict(getattr(meta, 'custom', None) or {})
        path = self.path / 'metadata.yaml'
        if self.path.is_dir() and path.exists():
            import yaml
            try:
                doc = yaml.safe_load(path.read_text(encoding='utf-8'))
                custom = doc['rosbag2_bagfile_information'].get('custom_data') or {}
                return {str(k): str(v) for k, v in custom.items()}
            except (yaml.YAMLError, KeyError, TypeError, AttributeError):
                return {}
        return {}

    def info(self) -> BagInfo:
        """Storage, time span, per-topic type, count and mean rate, custom metadata.

        For a damaged bag the counts come from a pass over the readable messages.
        """
        custom = self._custom()
        if self._reader is not None:
            r = self._reader
            counts = {name: (info.msgtype, int(info.msgcount)) for name, info in r.topics.items()}
            start, end, total = int(r.start_time), int(r.end_time), int(r.message_count)
        else:
            counts, start, end, total = {}, 0, 0, 0
            scan = McapScan(self._mcap)
            for topic, msgtype, ns, _ in scan.messages():
                start = ns if total == 0 else min(start, ns)
                end = max(end, ns)
                total += 1
                counts[topic] = (msgtype, counts.get(topic, (msgtype, 0))[1] + 1)
            # A killed recorder wrote no metadata.yaml, but the run's entries from the start.
            custom = {**scan.metadata.get(RUN_METADATA, {}), **custom}
        span = (end - start) * 1e-9
        topics = tuple(TopicSummary(name, msgtype, n, n / span if span > 0 else None)
                       for name, (msgtype, n) in sorted(counts.items()))
        storage = 'mcap' if self.path.suffix == '.mcap' or any(
            p.suffix == '.mcap' for p in self.path.glob('*')) else 'sqlite3'
        return BagInfo(str(self.path), storage, start, end, total, topics, custom)

    def messages(self, topics: Sequence[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Yield ``(topic, bag_time_ns, message)`` in bag order; topics without the leading '/'.

        :raises BagReadError: after the last readable message, when the bag is truncated or
            corrupted.
        """
        from rosbags.rosbag2 import ReaderError
        from rosbags.serde import SerdeError

        wanted = None if topics is None else {t.lstrip('/') for t in topics}
        count = 0
        try:
            if self._reader is not None:
                conns = [c for c in self._reader.connections
                         if wanted is None or c.topic.lstrip('/') in wanted]
                for conn, ns, raw in self._reader.messages(connections=conns):
                    msg = self._ts.deserialize_cdr(raw, conn.msgtype)
                    count += 1
                    yield conn.topic.lstrip('/'), int(ns), msg
                return
            scan = McapScan(self._mcap)
            for topic, msgtype, ns, raw in scan.messages():
                name = topic.lstrip('/')
                if wanted is None or name in wanted:
                    msg = self._ts.deserialize_cdr(raw, msgtype)
                    count += 1
                    yield name, ns, msg
            reason = scan.stopped or self.damaged
        except (ReaderError, SerdeError, ValueError, KeyError, IndexError, OSError, EOFError,
                AssertionError, OverflowError) as exc:
            reason = f'{type(exc).__name__}: {exc}'
        if reason:
            raise BagReadError(f'bag {self.path} is truncated or corrupted; read {count} '
                               f'messages before: {reason}')


def stamp_ns(msg: Any) -> int:
    """Header stamp of a stamped message, ns."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
