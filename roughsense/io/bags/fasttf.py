"""A fast reader of ``tf2_msgs/msg/TFMessage`` in little-endian CDR (ROS 2 sqlite3 and mcap bags;
the replay's second most frequent message: tens per second), the counterpart of
:mod:`roughsense.io.bags.fastcdr` for the IMU.

:func:`tf_decoder` gives, for an open ROS 2 reader whose ``TFMessage`` (and the types in it) are
the standard definitions, a function ``raw -> message or None`` that reads every transform's
header stamp, frame ids, translation and rotation with a few ``struct`` calls (rosbags'
generated deserialiser is ~10x slower). It accepts what rosbags accepts — the encapsulation,
each string's length, terminator and UTF-8, the sequence fitting in the data, at most 3
trailing bytes — and returns None for anything else, so the caller falls back to
``reader.deserialize`` (which raises what it raises). The values are those rosbags reads
(``tests/io/test_fasttf.py``).
"""

from __future__ import annotations

import struct
from collections.abc import Callable

from roughsense.io.bags.fastcdr import Header, Time, Vector3, fast_decoder

TF = "tf2_msgs/msg/TFMessage"
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iII")  # stamp.sec, stamp.nanosec, frame_id length
_POSE = struct.Struct("<7d")  # translation x, y, z, rotation x, y, z, w
_MIN_TRANSFORM = 8 + 4 + 1 + 4 + 1 + 7 * 8  # stamp, two one-byte strings, the doubles


class Quaternion:
    __slots__ = ("w", "x", "y", "z")

    def __init__(self, x: float, y: float, z: float, w: float):
        self.x, self.y, self.z, self.w = x, y, z, w


class Transform:
    __slots__ = ("rotation", "translation")

    def __init__(self, translation: Vector3, rotation: Quaternion):
        self.translation, self.rotation = translation, rotation


class TransformStamped:
    __slots__ = ("child_frame_id", "header", "transform")

    def __init__(self, header: Header, child_frame_id: str, transform: Transform):
        self.header, self.child_frame_id, self.transform = header, child_frame_id, transform


class TFMessage:
    """What the TF handler reads of a ``tf2_msgs/msg/TFMessage``: ``transforms``."""

    __slots__ = ("transforms",)

    def __init__(self, transforms: list):
        self.transforms = transforms


def _string(data, pos: int) -> tuple[str, int] | None:
    """The CDR string at ``pos`` (4-aligned length incl. the terminator) and the position after it."""
    pos = (pos + 3) & -4
    if pos + 4 > len(data):
        return None
    (size,) = _U32.unpack_from(data, pos)
    end = pos + 4 + size
    if size < 1 or end > len(data) or data[end - 1] != 0:
        return None
    try:
        return bytes(data[pos + 4 : end - 1]).decode(), end
    except UnicodeDecodeError:
        return None


def decode_tf_le(raw) -> TFMessage | None:
    """The TF message in ``raw`` (little-endian CDR), or None if rosbags should decide."""
    n = len(raw)
    if n < 8 or raw[0] != 0 or raw[1] != 1:
        return None
    data = memoryview(raw)[4:]
    (count,) = _U32.unpack_from(data, 0)
    if count * _MIN_TRANSFORM > len(data):
        return None
    pos = 4
    out = []
    for _ in range(count):
        if pos + 12 > len(data):
            return None
        sec, nsec, size = _STAMP.unpack_from(data, pos)
        end = pos + 12 + size
        if size < 1 or end > len(data) or data[end - 1] != 0:
            return None
        try:
            frame = bytes(data[pos + 12 : end - 1]).decode()
        except UnicodeDecodeError:
            return None
        got = _string(data, end)
        if got is None:
            return None
        child, pos = got
        pos = (pos + 7) & -8
        if pos + 56 > len(data):
            return None
        tx, ty, tz, qx, qy, qz, qw = _POSE.unpack_from(data, pos)
        pos += 56
        out.append(
            TransformStamped(
                Header(Time(sec, nsec), frame),
                child,
                Transform(Vector3(tx, ty, tz), Quaternion(qx, qy, qz, qw)),
            )
        )
    if pos + 3 < len(data):
        return None
    return TFMessage(out)


def tf_decoder(reader) -> Callable | None:
    """:func:`decode_tf_le` where the bag's ``tf2_msgs/msg/TFMessage`` is the standard one."""
    return fast_decoder(reader, TF, decode_tf_le)


__all__ = ["TF", "decode_tf_le", "tf_decoder"]
