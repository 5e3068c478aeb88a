"""A fast reader of the one message a replay reads most: ``sensor_msgs/msg/Imu`` in little-endian
CDR (ROS 2 sqlite3 and mcap bags; 200+ per second of a run).

:func:`imu_decoder` gives, for an open ROS 2 reader whose ``sensor_msgs/msg/Imu`` (and the
types in it) are the standard definitions, a function ``raw -> message or None`` that reads the
header stamp, the frame id and the linear acceleration with three ``struct`` calls (rosbags'
generated deserialiser builds every field: ~8x slower). It accepts exactly what rosbags accepts
— the encapsulation, the string's length and terminator, its UTF-8, the size of the rest and at
most 3 trailing bytes — and returns None for anything else, so the caller falls back to
``reader.deserialize`` (which raises what it raises). The values are those rosbags reads (the
same bytes unpacked the same way; ``tests/io/test_fastcdr.py``).
"""

from __future__ import annotations

import struct
from collections.abc import Callable

IMU = "sensor_msgs/msg/Imu"
_HEAD = struct.Struct("<iII")  # stamp.sec, stamp.nanosec, frame_id length
_ACC = struct.Struct("<3d")
_BODY = 37 * 8  # orientation 4, its covariance 9, angular velocity 3 + 9, linear acceleration 3 + 9
_ACC_AT = (4 + 9 + 3 + 9) * 8


class Time:
    __slots__ = ("nanosec", "sec")

    def __init__(self, sec: int, nanosec: int):
        self.sec, self.nanosec = sec, nanosec


class Header:
    __slots__ = ("frame_id", "stamp")

    def __init__(self, stamp: Time, frame_id: str):
        self.stamp, self.frame_id = stamp, frame_id


class Vector3:
    __slots__ = ("x", "y", "z")

    def __init__(self, x: float, y: float, z: float):
        self.x, self.y, self.z = x, y, z


class Imu:
    """What the IMU handler reads of a ``sensor_msgs/msg/Imu``: ``header``, ``linear_acceleration``."""

    __slots__ = ("header", "linear_acceleration")

    def __init__(self, header: Header, linear_acceleration: Vector3):
        self.header, self.linear_acceleration = header, linear_acceleration


def decode_imu_le(raw) -> Imu | None:
    """The IMU message in ``raw`` (little-endian CDR), or None if rosbags should decide."""
    n = len(raw)
    if n < 4 + 12 or raw[0] != 0 or raw[1] != 1:
        return None
    data = memoryview(raw)[4:]
    sec, nsec, size = _HEAD.unpack_from(data, 0)
    end = 12 + size
    if size < 1 or end > len(data) or data[end - 1] != 0:
        return None
    try:
        frame = bytes(data[12 : end - 1]).decode()
    except UnicodeDecodeError:
        return None
    pos = (end + 7) & -8
    stop = pos + _BODY
    if stop > len(data) or stop + 4 + 3 < n:
        return None
    ax, ay, az = _ACC.unpack_from(data, pos + _ACC_AT)
    return Imu(Header(Time(sec, nsec), frame), Vector3(ax, ay, az))


#: per message type, the standard definitions its fast path assumes (rosbags' field tables, ROS 2)
_STANDARD: dict[str, dict] = {}


def _standard(name: str) -> dict:
    if name not in _STANDARD:
        from roughsense.io.ros.messages import typestore

        ts = typestore(2)
        _STANDARD[name] = {t: ts.fielddefs[t] for t in message_types(ts, name)}
    return _STANDARD[name]


def message_types(ts, name: str, seen: set | None = None) -> set:
    """``name`` and every message type nested in it, in typestore ``ts``."""
    seen = set() if seen is None else seen
    if name in seen or name not in ts.fielddefs:
        return seen
    seen.add(name)
    for _, desc in ts.fielddefs[name][1]:
        for part in _flatten(desc):
            if isinstance(part, str) and part in ts.fielddefs:
                message_types(ts, part, seen)
    return seen


def _flatten(x):
    if isinstance(x, (tuple, list)):
        for y in x:
            yield from _flatten(y)
    else:
        yield x


def fast_decoder(reader, name: str, decode: Callable) -> Callable | None:
    """``decode`` if ``reader`` (rosbags AnyReader) reads ROS 2 CDR and knows message type
    ``name`` (and every type nested in it) by the standard definitions; None otherwise (use its
    deserialize)."""
    try:
        if not getattr(reader, "is2", False):
            return None
        ts = reader.typestore
        std = _standard(name)
        if {t: ts.fielddefs.get(t) for t in std} != std:
            return None
    except Exception:  # noqa: BLE001 - anything unusual: the general path
        return None
    return decode


def imu_decoder(reader) -> Callable | None:
    """:func:`decode_imu_le` where the bag's ``sensor_msgs/msg/Imu`` is the standard one."""
    return fast_decoder(reader, IMU, decode_imu_le)


__all__ = ["imu_decoder", "decode_imu_le", "IMU"]
