"""Hand-rolled CDR (XCDR1) of ``sensor_msgs/JointState`` and of a message header's stamp.

Nodes publish and take JointState as bytes (little endian) without building Python message
objects; the channel reads only the header stamp of what it forwards (either byte order).

rclpy spends tens of microseconds converting a JointState to and from Python; at 1 kHz per
topic that is a large share of a core. The layout is the standard one (alignment relative to
the payload after the 4-byte encapsulation header); ``tests/teleop_runtime/test_cdr.py`` checks
it against ``rclpy.serialization``.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

__all__ = ['JointStateCodec', 'decode_joint_state', 'encode_joint_state', 'header_stamp_ns']

_HDR = b'\x00\x01\x00\x00'  # CDR_LE, no options
_LITTLE_ENDIAN = (0x01, 0x03)  # second byte of the encapsulation: CDR_LE, PL_CDR_LE
_BIG_ENDIAN = (0x00, 0x02)  # CDR_BE, PL_CDR_BE
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')


def _pad(buf: bytearray, align: int) -> None:
    # Alignment is relative to the payload, which starts after the 4-byte header.
    buf.extend(b'\x00' * (-(len(buf) - 4) % align))


def _string(buf: bytearray, text: str) -> None:
    raw = text.encode('utf-8') + b'\x00'
    _pad(buf, 4)
    buf.extend(_U32.pack(len(raw)))
    buf.extend(raw)


def encode_joint_state(stamp_ns: int, frame_id: str, names: Sequence[str],
                       position: Sequence[float], velocity: Sequence[float],
                       effort: Sequence[float]) -> bytes:
    """Serialize a JointState (reference encoder; :class:`JointStateCodec` is the fast path)."""
    buf = bytearray(_HDR)
    buf.extend(_STAMP.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000))
    _string(buf, frame_id)
    _pad(buf, 4)
    buf.extend(_U32.pack(len(names)))
    for name in names:
        _string(buf, name)
    for arr in (position, velocity, effort):
        _pad(buf, 4)
        buf.extend(_U32.pack(len(arr)))
        if arr:
            _pad(buf, 8)
            buf.extend(struct.pack(f'<{len(arr)}d', *arr))
    return bytes(buf)


def _align(off: int, align: int) -> int:
    return off + (-(off - 4) % align)


def _skip_frame_and_names(data: bytes) -> int:
    """Offset just past header.frame_id and the name list of a serialized JointState."""
    off = 12
    (n,) = _U32.unpack_from(data, off)
    off += 4 + n
    off = _align(off, 4)
    (count,) = _U32.unpack_from(data, off)
    off += 4
    for _ in range(count):
        off = _align(off, 4)
        (n,) = _U32.unpack_from(data, off)
        off += 4 + n
    return off


def decode_joint_state(data: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...],
                                             tuple[float, ...]]:
    """(stamp_ns, position, velocity, effort) of a serialized little-endian JointState.

    :raises ValueError: big-endian or truncated data.
    """
    if len(data) < 16 or data[1] not in _LITTLE_ENDIAN:
        raise ValueError('expected a little-endian CDR JointState')
    stamp = header_stamp_ns(data)
    try:
        off = _skip_frame_and_names(data)
        arrays = []
        for _ in range(3):
            off = _align(off, 4)
            (n,) = _U32.unpack_from(data, off)
            off += 4
            if n:
                off = _align(off, 8)
                arrays.append(struct.unpack_from(f'<{n}d', data, off))
                off += 8 * n
            else:
                arrays.append(())
    except struct.error as exc:
        # Callers refuse bad samples by catching ValueError; a cut-off sample is one of them.
        raise ValueError(f'truncated JointState ({len(data)} bytes): {exc}') from None
    return stamp, arrays[0], arrays[1], arrays[2]


class JointStateCodec:
    """Fast encoder of a two-joint JointState with fixed frame and names.

    :param names: the two joint names.
    :param frame_id: header frame.
    """

    def __init__(self, names: Sequence[str], frame_id: str = ''):
        template = encode_joint_state(0, frame_id, names, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
        self._template = bytearray(template)
        pos, vel, eff = self._find_offsets(template)
        self._offsets = (pos, vel, eff)
        self._pack = struct.Struct('<2d')

    @staticmethod
    def _find_offsets(template: bytes) -> tuple[int, int, int]:
        off = _skip_frame_and_names(template)
        out = []
        for _ in range(3):
            off = _align(off, 4) + 4
            off = _align(off, 8)
            out.append(off)
            off += 16
        return out[0], out[1], out[2]

    def encode(self, stamp_ns: int, q0: float, q1: float, qd0: float, qd1: float,
               tau0: float,
               tau1: float) -> bytes:
        """Return the serialized JointState with these values."""
        buf = self._template
        _STAMP.pack_into(buf, 4, stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
        pos, vel, eff = self._offsets
        self._pack.pack_into(buf, pos, q0, q1)
        self._pack.pack_into(buf, vel, qd0, qd1)
        self._pack.pack_into(buf, eff, tau0, tau1)
        return bytes(buf)


def header_stamp_ns(data: bytes) -> int:
    """Header stamp (ns) of a serialized message whose first field is a ``std_msgs/Header``.

    :raises ValueError: too short, or an unknown CDR encapsulation.
    """
    if len(data) < 12:
        raise ValueError(f'serialized message too short for a header: {len(data)} bytes')
    kind = data[1]
    if kind in _LITTLE_ENDIAN:
        sec, nsec = _STAMP.unpack_from(data, 4)
    elif kind in _BIG_ENDIAN:
        sec, nsec = _STAMP_BE.unpack_from(data, 4)
    else:
        raise ValueError(f'unknown CDR encapsulation 0x{data[0]:02x}{data[1]:02x}')
    return int(sec) * 1_000_000_000 + int(nsec)
