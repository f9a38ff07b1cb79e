"""Fast decoding of many ``sensor_msgs/msg/JointState`` messages that share one layout.

Units: stamps in ns (int64), positions and efforts as recorded (ROS: rad and N·m).

rosbags' ``deserialize_cdr`` costs about 10 µs a message (10 s for 10⁶). A joint-state
publisher, though, sends the same frame id and joint names every time, so every message
has the same length and the same bytes up to the end of the names; only the stamp and
the numbers change. :class:`Layout` finds the offsets from one message (little-endian
CDR, checked against rosbags' own decoding of it) and :meth:`Layout.decode` reads a chunk
of same-layout messages with NumPy, one row per message. Messages that do not match the
layout byte for byte (other names, other lengths, big-endian) are left to the caller's
slow path, so a match is never a guess.

CDR (the OMG XCDR1 encoding ROS 2 uses): a 4-byte encapsulation header (``00 01``:
little-endian), then the fields, each aligned to its own size counted from the end of the
header; strings are a uint32 length (including the NUL) and the bytes; sequences a uint32
count and the elements.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

__all__ = ["Layout", "parse_layout"]

_LE_HEADER = b"\x00\x01"
_U32 = struct.Struct("<I")
_BASE = 4  # alignment is counted from the end of the encapsulation header


def _align(offset: int, size: int) -> int:
    return _BASE + (offset - _BASE + size - 1) // size * size


@dataclass(frozen=True)
class Layout:
    """Where the fields of one JointState layout lie (byte offsets into a message).

    ``length`` is the message length; ``prefix`` the bytes ``[12, names_end)`` every
    message of the layout shares (frame id and names); ``counts`` the uint32 offsets and
    values of the position, velocity and effort counts; ``position`` and ``effort`` the
    offsets of the float64 arrays; ``names`` the joint names; ``velocity`` the offset of the
    velocity array, or −1 where the layout carries none (or not one per name).
    """

    length: int
    prefix: bytes
    names: tuple[str, ...]
    counts: tuple[tuple[int, int], ...]
    position: int
    effort: int
    velocity: int = -1

    def decode_velocity(self, raws: list[bytes]) -> np.ndarray | None:
        """The velocities (m, k) of messages that match this layout, or None if it has none."""
        if self.velocity < 0:
            return None
        k = len(self.names)
        block = np.frombuffer(b"".join(raws), dtype=np.uint8).reshape(len(raws), self.length)
        return np.ascontiguousarray(block[:, self.velocity:self.velocity + 8 * k]).view("<f8")

    def matches(self, raw: bytes | memoryview) -> bool:
        """Whether `raw` has this layout's length, header, frame id and names."""
        return (len(raw) == self.length and raw[:2] == _LE_HEADER
                and raw[12:12 + len(self.prefix)] == self.prefix)

    def decode(self, raws: list[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Stamps, positions and efforts of messages that all match this layout.

        Parameters
        ----------
        raws : list of bytes
            m messages of :attr:`length` bytes each.

        Returns
        -------
        stamp_ns : ndarray, shape (m,), int64
            ``header.stamp`` in ns.
        position, effort : ndarray, shape (m, k), float64
            In the order of :attr:`names` (k names).
        ok : ndarray, shape (m,), bool
            False where the encapsulation, frame id, names or a count differ from the
            layout's (those rows are not valid: decode them another way).
        """
        block = np.frombuffer(b"".join(raws), dtype=np.uint8).reshape(len(raws), self.length)
        prefix = np.frombuffer(self.prefix, dtype=np.uint8)
        ok = (block[:, 0] == 0) & (block[:, 1] == 1)
        ok &= (block[:, 12:12 + len(prefix)] == prefix).all(axis=1)
        for offset, value in self.counts:
            ok &= np.ascontiguousarray(block[:, offset:offset + 4]).view("<u4")[:, 0] == value
        head = np.ascontiguousarray(block[:, 4:12])
        stamp = head[:, :4].copy().view("<i4")[:, 0].astype(np.int64) * 1_000_000_000
        stamp += head[:, 4:].copy().view("<u4")[:, 0].astype(np.int64)
        k = len(self.names)
        position = np.ascontiguousarray(block[:, self.position:self.position + 8 * k]).view("<f8")
        effort = np.ascontiguousarray(block[:, self.effort:self.effort + 8 * k]).view("<f8")
        return stamp, position, effort, ok


def parse_layout(raw: bytes) -> Layout | None:
    """The layout of one little-endian JointState message, or None if it cannot be used.

    None for big-endian CDR, truncated data, or position/effort counts that differ from
    the number of names (the slow path then reads each message and says what is wrong).
    """
    try:
        if raw[:2] != _LE_HEADER:
            return None
        offset = _BASE + 8  # header.stamp: int32 sec, uint32 nanosec
        (size,) = _U32.unpack_from(raw, offset)
        offset += 4 + size
        offset = _align(offset, 4)
        (count,) = _U32.unpack_from(raw, offset)
        offset += 4
        if count > len(raw):
            return None
        names = []
        for _ in range(count):
            offset = _align(offset, 4)
            (size,) = _U32.unpack_from(raw, offset)
            offset += 4
            if size == 0 or offset + size > len(raw):
                return None
            names.append(raw[offset:offset + size - 1].decode("utf-8"))
            offset += size
        prefix = bytes(raw[12:offset])
        counts, arrays = [], []
        for _field in ("position", "velocity", "effort"):
            offset = _align(offset, 4)
            (size,) = _U32.unpack_from(raw, offset)
            counts.append((offset, size))
            offset += 4
            if size:
                offset = _align(offset, 8)
            arrays.append(offset)
            offset += 8 * size
        if offset != len(raw) or counts[0][1] != count or counts[2][1] != count:
            return None
        return Layout(length=len(raw), prefix=prefix, names=tuple(names), counts=tuple(counts),
                      position=arrays[0], effort=arrays[2], velocity=arrays[1] if counts[1][1] == count else -1)
    except (struct.error, UnicodeDecodeError, IndexError):
        return None
