"""Message adapters: one handler per ROS message type, behind the mapping :data:`ADAPTERS`.

A handler turns one deserialised message into records of :mod:`roughsense.core.records` and
hands them to the replay (:class:`~roughsense.io.bags.replay.Replay`: ``stamp``,
``check_stream``, ``push``, its ``tree``, ``cfg`` and ``report``); the replay owns the time
policy (stamps, re-sorting window, time jumps, gaps), the handlers own the message fields:

=================================  ======  ==========================================================
message type                       role    records
=================================  ======  ==========================================================
``sensor_msgs/msg/Imu``            imu     :class:`ImuSample` of ``linear_acceleration``
``sensor_msgs/msg/PointCloud2``    cloud   :class:`CloudMap` (finite points, brought to the map frame)
``tf2_msgs/msg/TFMessage``,        tf      TF tree updates; a :class:`Pose` map → base each time the
``tf/msg/tfMessage``                       lowest dynamic edge of the chain is updated
``nav_msgs/msg/Odometry``          odom    :class:`Pose` (``pose_source=odom``) and/or :class:`Speed`
                                           = norm of the twist's linear velocity (``speed_source=odom``)
``geometry_msgs/msg/Twist``,       twist   :class:`Speed` = ``|linear.x|``
``geometry_msgs/msg/TwistStamped``
=================================  ======  ==========================================================

The message types a configured topic may have (checked when a bag is opened) come from this
table too: :func:`msgtypes`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from roughsense.core.records import CloudMap, ImuSample, Pose, Speed
from roughsense.io.bags.report import tally
from roughsense.io.ros.pointcloud2 import decode_pointcloud2
from roughsense.io.ros.tf_tree import IDENTITY, apply, compose


def frame_id(name: str) -> str:
    """Frame ids without a leading slash (ROS 1 bags often write '/map')."""
    return str(name).lstrip("/")


def _pose(t_ns: int, T) -> Pose:
    return Pose(t_ns / 1e9, T[0], T[1], T[2], T[3], T[4], T[5], T[6])


def on_imu(rp, topic: str, msg, bag_ns: int) -> None:
    a = msg.linear_acceleration
    ax, ay, az = float(a.x), float(a.y), float(a.z)
    if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)):
        tally(rp.report.nonfinite, topic)
        return
    t = rp.stamp(topic, msg, bag_ns)
    rp.check_stream(topic, t, jumps=True)
    rp.push(t, ImuSample(t / 1e9, ax, ay, az))


def on_twist(rp, topic: str, msg, bag_ns: int) -> None:
    tw = getattr(msg, "twist", msg)  # TwistStamped or Twist
    v = abs(float(tw.linear.x))
    if not math.isfinite(v):
        tally(rp.report.nonfinite, topic)
        return
    t = rp.stamp(topic, msg, bag_ns)
    rp.check_stream(topic, t, jumps=False)
    rp.push(t, Speed(t / 1e9, v))


def on_tf(rp, topic: str, msg, bag_ns: int) -> None:
    cfg, rep, tree = rp.cfg, rp.report, rp.tree
    static = topic == cfg.tf_static_topic
    updated: dict[str, int] = {}
    for ts in msg.transforms:
        tr = ts.transform
        t = (
            tr.translation.x,
            tr.translation.y,
            tr.translation.z,
            tr.rotation.x,
            tr.rotation.y,
            tr.rotation.z,
            tr.rotation.w,
        )
        parent, child = frame_id(ts.header.frame_id), frame_id(ts.child_frame_id)
        t_ns = rp.stamp(topic, ts, bag_ns)
        if not tree.set(parent, child, t, t_ns, static=static):
            tally(rep.nonfinite, topic)
            continue
        updated[child] = t_ns
    if tree.reparented:
        rep.reparented.extend(tree.reparented)
        tree.reparented.clear()
    if static or cfg.pose_source != "tf" or not updated:
        return
    path = tree.path(cfg.map_frame, cfg.base_frame)
    if path is None:
        if cfg.base_frame in updated:
            rep.poses_unresolved += 1
        return
    chain = path[0] + path[1]
    trigger = next((c for c in chain if not tree.edges[c].static), None)
    if trigger is None or trigger not in updated:
        return
    T = tree.lookup(cfg.map_frame, cfg.base_frame)
    t_ns = updated[trigger]
    rp.check_stream(rp.pose_label, t_ns, jumps=True)
    rp.push(t_ns, _pose(t_ns, T))


def on_odom(rp, topic: str, msg, bag_ns: int) -> None:
    cfg, rep = rp.cfg, rp.report
    t = rp.stamp(topic, msg, bag_ns)
    if cfg.speed_source == "odom":
        lv = msg.twist.twist.linear
        v = math.sqrt(float(lv.x) ** 2 + float(lv.y) ** 2 + float(lv.z) ** 2)
        if math.isfinite(v):
            rp.push(t, Speed(t / 1e9, v))
        else:
            tally(rep.nonfinite, topic)
    if cfg.pose_source == "odom":
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        T_fc = (float(p.x), float(p.y), float(p.z), float(q.x), float(q.y), float(q.z), float(q.w))
        if not all(math.isfinite(c) for c in T_fc) or not any(T_fc[3:]):
            tally(rep.nonfinite, topic)
            return
        parent = frame_id(msg.header.frame_id) or cfg.map_frame
        child = frame_id(msg.child_frame_id) or cfg.base_frame
        T_mp = rp.tree.lookup(cfg.map_frame, parent)
        T_cb = rp.tree.lookup(child, cfg.base_frame)
        if T_mp is None or T_cb is None:
            rep.poses_unresolved += 1
            return
        n = math.sqrt(sum(c * c for c in T_fc[3:]))
        qx, qy, qz, qw = (c / n for c in T_fc[3:])
        T_fc = (T_fc[0], T_fc[1], T_fc[2], qx, qy, qz, qw)
        rp.check_stream(rp.pose_label, t, jumps=True)
        rp.push(t, _pose(t, compose(compose(T_mp, T_fc), T_cb)))


def on_cloud(rp, topic: str, msg, bag_ns: int) -> None:
    cfg, rep = rp.cfg, rp.report
    rp.clouds_seen += 1
    t = rp.stamp(topic, msg, bag_ns)
    cloud = decode_pointcloud2(
        msg, extra=rp.cloud_fields, source=f"{topic} message at bag time {bag_ns / 1e9:.3f} s"
    )
    frame = frame_id(cloud.frame_id) or cfg.map_frame
    pts = cloud.xyz
    if frame != cfg.map_frame:
        T = rp.tree.lookup(cfg.map_frame, frame)
        if T is None:
            tally(rep.clouds_unresolved, frame)
            return
        if T != IDENTITY:
            pts = apply(T, pts)
    rep.nan_points += cloud.n_dropped
    rp.check_stream(topic, t, jumps=False)
    meta = {"topic": topic, "source_frame": frame, "n_total": cloud.n_total, "n_dropped": cloud.n_dropped}
    if cloud.fields:
        meta["fields"] = cloud.fields
    rp.push(t, CloudMap(t / 1e9, pts, cfg.map_frame, meta))


@dataclass(frozen=True)
class Adapter:
    """The role a message type plays (imu, cloud, tf, odom, twist) and its handler
    ``handle(replay, topic, msg, bag_ns)``."""

    role: str
    handle: Callable[[Any, str, Any, int], None]


#: ROS message type -> adapter.
ADAPTERS: Mapping[str, Adapter] = MappingProxyType(
    {
        "sensor_msgs/msg/Imu": Adapter("imu", on_imu),
        "sensor_msgs/msg/PointCloud2": Adapter("cloud", on_cloud),
        "tf2_msgs/msg/TFMessage": Adapter("tf", on_tf),
        "tf/msg/tfMessage": Adapter("tf", on_tf),
        "nav_msgs/msg/Odometry": Adapter("odom", on_odom),
        "geometry_msgs/msg/Twist": Adapter("twist", on_twist),
        "geometry_msgs/msg/TwistStamped": Adapter("twist", on_twist),
    }
)


def msgtypes(role: str) -> tuple[str, ...]:
    """The message types of :data:`ADAPTERS` that play ``role``."""
    return tuple(t for t, a in ADAPTERS.items() if a.role == role)


__all__ = ["ADAPTERS", "Adapter", "msgtypes", "frame_id"]
