"""Hand-rolled CDR of the two hot-path messages: ``sensor_msgs/JointState`` and ``rosgraph_msgs/Clock``.

The loop topics carry one message per plant tick, so the nodes publish serialized bytes and
subscribe with ``raw=True``: packing a fixed layout with ``struct`` is much cheaper than the
rclpy message classes, which convert names and arrays on every message. The bytes are exact
XCDR1 little-endian (zero padding, no trailing bytes; unlike
``rclpy.serialization.serialize_message``, which appends stray bytes after an empty float64
sequence), so rclpy, rosbags and the mcap decoder read them.

Layout of JointState (alignment relative to the end of the 4-byte encapsulation header):
``int32 sec, uint32 nanosec, string frame_id, sequence<string> name, sequence<double> position,
velocity, effort``; a string is ``uint32 len(+NUL)``, bytes, NUL; a non-empty double sequence
is ``uint32 count``, padding to 8, the doubles. Here velocity and effort are always empty.
"""
from __future__ import annotations

import struct
from typing import Sequence

__all__ = ["JointStateCodec", "parse_joint_state", "encode_clock", "decode_clock", "ENCAPSULATION"]

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little-endian
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


def _pad(body: bytearray, align: int) -> None:
    body.extend(b"\0" * ((-len(body)) % align))


def _string(body: bytearray, text: str) -> None:
    _pad(body, 4)
    raw = text.encode("utf-8") + b"\0"
    body += _U32.pack(len(raw)) + raw


class JointStateCodec:
    """Fixed-layout JointState: ``names`` and ``frame_id`` fixed, values in ``position``.

    ``encode(sec, nanosec, values) -> bytes``; ``decode(data) -> (sec, nanosec, values)`` or
    ``None`` when ``data`` does not have this layout (other names, frame or lengths): parse it
    with :func:`parse_joint_state` then.
    """

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        self.names = tuple(names)
        self.frame_id = frame_id
        body = bytearray(8)  # stamp
        _string(body, frame_id)
        _pad(body, 4)
        body += _U32.pack(len(self.names))
        for n in self.names:
            _string(body, n)
        _pad(body, 4)
        body += _U32.pack(len(self.names))
        if self.names:
            _pad(body, 8)
        self._values_offset = 4 + len(body)
        self._mid = bytes(body[8:])  # everything between the stamp and the doubles
        self._values = struct.Struct("<%dd" % len(self.names))
        tail = bytearray()
        end = len(body) + self._values.size
        for _ in range(2):  # empty velocity and effort: count 0 (4-aligned)
            pad = (-(end + len(tail))) % 4
            tail += b"\0" * pad + _U32.pack(0)
        self._tail = bytes(tail)
        self.size = self._values_offset + self._values.size + len(self._tail)
        self._mid_end = 4 + 8 + len(self._mid)

    def encode(self, sec: int, nanosec: int, values: Sequence[float]) -> bytes:
        """Serialize one message: stamp ``sec.nanosec``, ``position = values`` (one per name)."""
        return ENCAPSULATION + _STAMP.pack(sec, nanosec) + self._mid + self._values.pack(*values) + self._tail

    def decode(self, data: bytes) -> tuple[int, int, tuple[float, ...]] | None:
        """``(sec, nanosec, values)`` of a message of this layout; None for any other layout."""
        if len(data) != self.size or data[12:self._mid_end] != self._mid or data[:2] != b"\x00\x01":
            return None
        sec, nanosec = _STAMP.unpack_from(data, 4)
        return sec, nanosec, self._values.unpack_from(data, self._values_offset)


def parse_joint_state(data: bytes) -> tuple[int, int, str, list[str], list[float], list[float], list[float]]:
    """Decode any little-endian CDR ``sensor_msgs/JointState``.

    Parameters
    ----------
    data : bytes
        Serialized message, encapsulation header included.

    Returns
    -------
    tuple
        ``(sec, nanosec, frame_id, name, position, velocity, effort)``; ``ValueError`` on a
        malformed or big-endian buffer.
    """
    if len(data) < 16 or data[:2] != b"\x00\x01":
        raise ValueError(f"JointState buffer of {len(data)} bytes is not little-endian CDR")
    pos = 4

    def align(p: int, a: int) -> int:
        return p + ((-(p - 4)) % a)

    def u32(p: int) -> tuple[int, int]:
        p = align(p, 4)
        if p + 4 > len(data):
            raise ValueError("JointState buffer is truncated")
        return _U32.unpack_from(data, p)[0], p + 4

    def string(p: int) -> tuple[str, int]:
        n, p = u32(p)
        if n < 1 or p + n > len(data):
            raise ValueError("JointState buffer has a malformed string")
        return data[p:p + n - 1].decode("utf-8"), p + n

    def doubles(p: int) -> tuple[list[float], int]:
        n, p = u32(p)
        if n == 0:
            return [], p
        p = align(p, 8)
        if p + 8 * n > len(data):
            raise ValueError("JointState buffer is truncated")
        return list(struct.unpack_from("<%dd" % n, data, p)), p + 8 * n

    sec, nanosec = _STAMP.unpack_from(data, pos)
    frame, pos = string(pos + 8)
    count, pos = u32(pos)
    names = []
    for _ in range(count):
        s, pos = string(pos)
        names.append(s)
    position, pos = doubles(pos)
    velocity, pos = doubles(pos)
    effort, pos = doubles(pos)
    return sec, nanosec, frame, names, position, velocity, effort


_CLOCK = struct.Struct("<4siI")


def encode_clock(sec: int, nanosec: int) -> bytes:
    """Serialize ``rosgraph_msgs/Clock``.

    Parameters
    ----------
    sec, nanosec : int
        The time (a ``builtin_interfaces/Time``).

    Returns
    -------
    bytes
        Little-endian CDR, encapsulation header included.
    """
    return _CLOCK.pack(ENCAPSULATION, sec, nanosec)


def decode_clock(data: bytes) -> tuple[int, int]:
    """Deserialize ``rosgraph_msgs/Clock``.

    Parameters
    ----------
    data : bytes
        Bytes of :func:`encode_clock` (or any little-endian CDR Clock).

    Returns
    -------
    tuple of int
        ``(sec, nanosec)``.
    """
    _, sec, nanosec = _CLOCK.unpack_from(data, 0)
    return sec, nanosec
