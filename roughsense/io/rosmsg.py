"""ROS message helpers shared by the bag reader and writer (rosbags typestores, headers, stamps).

No ROS installation is needed: message classes come from rosbags' typestores. ROS 2 messages use
the Humble definitions (``sensor_msgs``, ``nav_msgs``, ``geometry_msgs``, ``tf2_msgs`` are the same
in every ROS 2 distribution for the fields used here); ROS 1 messages use Noetic's, with
``tf2_msgs/msg/TFMessage`` registered (rosbags' Noetic store lacks it).

    >>> ts = typestore(2)
    >>> hdr = make_header(ts, 1_500_000_000, "map")     # stamp in nanoseconds
    >>> stamp_ns(hdr.stamp)
    1500000000
"""

from __future__ import annotations

from functools import cache

#: ROS 1 definition of tf2_msgs/TFMessage (identical to ROS 2's).
_TF_MESSAGE_MSG = "geometry_msgs/TransformStamped[] transforms\n"


@cache
def typestore(ros_version: int):
    """The rosbags typestore used to build messages for ROS 1 or ROS 2 bags."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if ros_version == 1:
        ts = get_typestore(Stores.ROS1_NOETIC)
        if "tf2_msgs/msg/TFMessage" not in ts.fielddefs:
            ts.register(get_types_from_msg(_TF_MESSAGE_MSG, "tf2_msgs/msg/TFMessage"))
        return ts
    if ros_version == 2:
        return get_typestore(Stores.ROS2_HUMBLE)
    raise ValueError(f"ros_version must be 1 or 2, got {ros_version!r}")


def time_msg(ts, t_ns: int):
    """``builtin_interfaces/msg/Time`` of a stamp in integer nanoseconds."""
    t_ns = int(t_ns)
    return ts.types["builtin_interfaces/msg/Time"](sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def make_header(ts, t_ns: int, frame_id: str, seq: int = 0):
    """``std_msgs/msg/Header`` (ROS 1 headers also get ``seq``)."""
    cls = ts.types["std_msgs/msg/Header"]
    if "seq" in getattr(cls, "__dataclass_fields__", {}):
        return cls(seq=int(seq), stamp=time_msg(ts, t_ns), frame_id=frame_id)
    return cls(stamp=time_msg(ts, t_ns), frame_id=frame_id)


def stamp_ns(stamp) -> int:
    """Integer nanoseconds of a ``Time`` message (``sec``/``nanosec``; ROS 1 ``secs``/``nsecs`` too)."""
    sec = getattr(stamp, "sec", None)
    if sec is None:
        sec = getattr(stamp, "secs", 0)
    nsec = getattr(stamp, "nanosec", None)
    if nsec is None:
        nsec = getattr(stamp, "nsecs", 0)
    return int(sec) * 1_000_000_000 + int(nsec)


def ns_to_s(t_ns: int) -> float:
    """Seconds (float) of integer nanoseconds."""
    return t_ns / 1e9


def s_to_ns(t_s: float) -> int:
    """Integer nanoseconds of float seconds (rounded to the nearest nanosecond)."""
    return int(round(float(t_s) * 1e9))


__all__ = ["typestore", "time_msg", "make_header", "stamp_ns", "ns_to_s", "s_to_ns"]
