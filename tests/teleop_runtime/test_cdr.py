"""The hand-rolled JointState CDR agrees with rclpy's serialization (no DDS involved)."""

from __future__ import annotations

import struct

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from teleop_runtime.cdr import (
    JointStateCodec,
    decode_joint_state,
    encode_joint_state,
    header_stamp_ns,
)


def _msg(names: list[str], frame: str, pos: list[float], vel: list[float],
         eff: list[float]) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = 1_700_000_123, 456_789
    m.header.frame_id = frame
    m.name, m.position, m.velocity, m.effort = names, pos, vel, eff
    return m


@pytest.mark.parametrize(('names', 'frame', 'pos', 'vel', 'eff'), [
    (['master_joint1', 'master_joint2'], '', [1.5, -2.0], [0.25, 3.0], [7.0, -200.0]),
    (['a'], 'base_link', [1.0, 2.0, 3.0], [], [0.5]),
    ([], 'xyz', [], [], []),
])
def test_decode_reads_what_rclpy_writes(names: list[str], frame: str, pos: list[float],
                                        vel: list[float], eff: list[float]) -> None:
    """Stamp and arrays decode exactly, for any names, frame and array lengths."""
    data = serialize_message(_msg(names, frame, pos, vel, eff))
    stamp, p, v, e = decode_joint_state(data)
    assert stamp == 1_700_000_123 * 10**9 + 456_789
    assert (list(p), list(v), list(e)) == (pos, vel, eff)
    assert header_stamp_ns(data) == stamp


def test_rclpy_reads_what_the_codec_writes() -> None:
    """The fast encoder and the reference encoder produce messages rclpy deserializes."""
    codec = JointStateCodec(['master_joint1', 'master_joint2'])
    stamp = 1_700_000_123 * 10**9 + 456_789
    for data in (codec.encode(stamp, 1.5, -2.0, 0.25, 3.0, 7.0, -200.0),
                 encode_joint_state(stamp, '', ['master_joint1', 'master_joint2'],
                                    [1.5, -2.0], [0.25, 3.0], [7.0, -200.0])):
        m = deserialize_message(data, JointState)
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1_700_000_123, 456_789)
        assert list(m.name) == ['master_joint1', 'master_joint2']
        assert list(m.position) == [1.5, -2.0]
        assert list(m.velocity) == [0.25, 3.0]
        assert list(m.effort) == [7.0, -200.0]


def test_truncated_or_big_endian_data_is_refused() -> None:
    """Malformed input raises ValueError instead of returning garbage."""
    with pytest.raises(ValueError, match='little-endian'):
        decode_joint_state(b'\x00\x00\x00\x00' + bytes(40))
    with pytest.raises(ValueError, match='too short'):
        header_stamp_ns(b'\x00\x01\x00')
    # Cut anywhere after the header: still a ValueError (the nodes refuse and count it).
    whole = JointStateCodec(['master_joint1', 'master_joint2']).encode(
        1, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    assert decode_joint_state(whole)[0] == 1
    for cut in range(16, len(whole)):
        with pytest.raises(ValueError, match='truncated'):
            decode_joint_state(whole[:cut])


def test_header_stamp_reads_either_byte_order_and_refuses_unknown_encapsulations() -> None:
    """The channel forwards any JointState; only the JointState decoder needs little endian."""
    stamp = 1_700_000_123 * 10**9 + 456_789
    little = JointStateCodec(['a', 'b']).encode(stamp, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    big = b'\x00\x00\x00\x00' + struct.pack('>iI', 1_700_000_123, 456_789) + bytes(8)
    assert header_stamp_ns(little) == header_stamp_ns(big) == stamp
    with pytest.raises(ValueError, match='little-endian'):
        decode_joint_state(big + bytes(40))
    with pytest.raises(ValueError, match='unknown CDR encapsulation'):
        header_stamp_ns(b'\x00\x07' + little[2:])
