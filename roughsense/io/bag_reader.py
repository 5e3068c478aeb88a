"""Read a rover run from a ROS 1 ``.bag``, a ROS 2 sqlite3 bag or a ROS 2 ``.mcap`` bag, without ROS.

Built on ``rosbags.highlevel.AnyReader``. Topics and frames come from ``cfg.bag``
(:class:`~roughsense.config.BagConfig`: the paper's ``/livox/imu``, ``/cloud_map``, ``/tf`` +
``/tf_static`` for map → base_footprint or ``/odom``, ``/cmd_vel`` or the odometry twist for
the speed). The source yields typed records of :mod:`roughsense.core.records` in time order:

- :class:`~roughsense.core.records.ImuSample` (or :class:`~roughsense.core.records.ImuBatch` with
  ``records(batch_imu=True)``) — linear acceleration of every ``sensor_msgs/Imu`` message;
- :class:`~roughsense.core.records.Pose` — map → base, resolved through the TF chain
  (e.g. map → odom → base_footprint, any depth, through the lowest common ancestor);
- :class:`~roughsense.core.records.Speed` — ``|linear.x|`` of ``/cmd_vel`` (Twist or TwistStamped) or
  the norm of the odometry twist's linear velocity;
- :class:`~roughsense.core.records.CloudMap` — the decoded ``PointCloud2`` map (finite points only), in
  the map frame (transformed by TF when the cloud is published in another frame).

Time semantics
    A record's time is its header stamp (``bag.stamp_source = "header"``); a zero stamp, or a
    message without header (``geometry_msgs/Twist``), uses the bag (receive) time, and the report
    says so. ``stamp_source = "bag"`` uses receive times throughout. AnyReader yields messages in
    receive order; records are re-sorted by stamp across topics in a buffer of
    ``bag.reorder_window`` seconds. A record that arrives later than that window behind the
    stream is dropped and reported — except a cloud map, which is re-stamped to the current
    stream time (the map becomes available then) and reported.

TF semantics (latest transform, causal)
    Every edge of the TF tree keeps its latest transform (``/tf`` and ``/tf_static``, in receive
    order). A pose is emitted each time the *lowest dynamic edge* of the chain map → base (the
    first edge going up from the base frame that is not static; ``odom → base_footprint`` for
    the usual map → odom → base_footprint tree) is updated, with that transform's stamp, composed
    with the latest transforms of the other edges. No interpolation: with map → odom at a few Hz
    and odom → base_footprint at tens of Hz this is what a node doing ``lookupTransform`` at
    ``Time(0)`` sees. Poses are emitted once the chain can be resolved. With
    ``pose_source = "odom"`` the odometry pose (``header.frame_id`` → ``child_frame_id``) is
    brought to map → base through TF when those frames differ from the map / base frames.

Problems that do not stop the run — undecodable messages, non-finite values, out-of-order stamps,
time jumps, pose gaps, late records, clouds whose frame cannot be resolved, a truncated bag — are
collected in :attr:`BagSource.report` (a :class:`BagReport`) rather than raised. A missing
required topic (or one of the wrong type) raises :class:`~roughsense.errors.BagError` listing
the topics of the bag with their types and counts; a missing path raises
:class:`~roughsense.errors.InputFileError`, an unreadable bag :class:`~roughsense.errors.BagError`.

    >>> with open_bag("run.bag", cfg.bag) as bag:
    ...     print(bag.topics, bag.time_range)
    ...     for rec in bag.records():
    ...         estimator.feed(rec)
    ...     print("\\n".join(bag.report.warnings()))
"""

from __future__ import annotations

import heapq
import math
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from roughsense.config import BagConfig
from roughsense.core.records import CloudMap, ImuBatch, ImuSample, Pose, Speed
from roughsense.errors import BagError, InputFileError, PointCloudError
from roughsense.io.pointcloud2 import decode_pointcloud2
from roughsense.io.rosmsg import stamp_ns, typestore
from roughsense.io.tf_tree import IDENTITY, TfTree, apply, compose

IMU_TYPES = ("sensor_msgs/msg/Imu",)
CLOUD_TYPES = ("sensor_msgs/msg/PointCloud2",)
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")
ODOM_TYPES = ("nav_msgs/msg/Odometry",)
TWIST_TYPES = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")

#: Bag storage formats, by what :func:`bag_format` returns.
FORMATS = ("ros1", "ros2-sqlite3", "ros2-mcap")


@dataclass(frozen=True)
class TopicSummary:
    """A topic of a bag: message type and message count."""

    msgtype: str | None
    count: int


@dataclass
class BagReport:
    """Problems found while reading a bag (warnings, not errors). Counts are per topic."""

    path: str = ""
    corrupt: dict = field(default_factory=dict)  #: topic -> messages that could not be decoded
    corrupt_examples: list = field(default_factory=list)  #: first few decode errors (text)
    nonfinite: dict = field(default_factory=dict)  #: topic -> messages with NaN/inf values, skipped
    out_of_order: dict = field(default_factory=dict)  #: topic -> stamps earlier than the previous one
    late_dropped: dict = field(default_factory=dict)  #: topic -> records later than the reorder window
    late_clouds: int = 0  #: clouds re-stamped because they came late
    time_jumps: list = field(default_factory=list)  #: (topic, t_before [s], t_after [s])
    pose_gaps: list = field(default_factory=list)  #: (t_last_pose [s], t_next_pose [s])
    zero_stamps: dict = field(default_factory=dict)  #: topic -> zero header stamps (bag time used)
    no_header: set = field(default_factory=set)  #: topics without header (bag time used)
    nan_points: int = 0  #: non-finite cloud points dropped
    clouds_unresolved: dict = field(default_factory=dict)  #: cloud frame -> clouds skipped (no TF chain)
    poses_unresolved: int = 0  #: pose messages that could not be chained to map
    reparented: list = field(default_factory=list)  #: (frame, old parent, new parent)
    truncated: str | None = None  #: why reading stopped early, if it did
    counts: dict = field(default_factory=dict)  #: record type name -> records emitted

    @staticmethod
    def _inc(d: dict, key, n: int = 1) -> None:
        d[key] = d.get(key, 0) + n

    def warnings(self) -> list[str]:
        """One human-readable line per kind of problem."""
        out = []
        for topic, n in sorted(self.corrupt.items()):
            ex = next((e for e in self.corrupt_examples if e.startswith(topic + " ")), "")
            out.append(
                f"{topic}: {n} message(s) could not be decoded and were skipped" + (f" ({ex})" if ex else "")
            )
        for topic, n in sorted(self.nonfinite.items()):
            out.append(f"{topic}: {n} message(s) with non-finite values skipped")
        for topic, n in sorted(self.out_of_order.items()):
            out.append(
                f"{topic}: {n} stamp(s) earlier than the previous message (re-sorted within the window)"
            )
        for topic, n in sorted(self.late_dropped.items()):
            out.append(f"{topic}: {n} record(s) arrived later than the reorder window and were dropped")
        if self.late_clouds:
            out.append(f"{self.late_clouds} cloud map(s) arrived late and were re-stamped to the stream time")
        for topic, t0, t1 in self.time_jumps[:20]:
            out.append(f"{topic}: time jump of {t1 - t0:.3f} s (from {t0:.3f} s to {t1:.3f} s)")
        if len(self.time_jumps) > 20:
            out.append(f"... and {len(self.time_jumps) - 20} more time jumps")
        for t0, t1 in self.pose_gaps[:20]:
            out.append(f"no pose for {t1 - t0:.3f} s (from {t0:.3f} s to {t1:.3f} s)")
        if len(self.pose_gaps) > 20:
            out.append(f"... and {len(self.pose_gaps) - 20} more pose gaps")
        for topic, n in sorted(self.zero_stamps.items()):
            out.append(f"{topic}: {n} zero header stamp(s); bag time used")
        if self.nan_points:
            out.append(f"{self.nan_points} non-finite cloud point(s) dropped")
        for frame, n in sorted(self.clouds_unresolved.items()):
            out.append(f"{n} cloud(s) in frame '{frame}' skipped: no TF chain to the map frame at the time")
        if self.poses_unresolved:
            out.append(f"{self.poses_unresolved} pose update(s) could not be chained to the map frame")
        for frame, old, new in self.reparented[:5]:
            out.append(f"TF frame '{frame}' changed parent from '{old}' to '{new}'")
        if self.truncated:
            out.append(f"reading stopped early: {self.truncated}")
        return out

    def notes(self) -> list[str]:
        """Expected facts worth knowing that are not problems (e.g. stamps taken from bag time)."""
        return [
            f"{topic}: messages have no header; bag (receive) time used" for topic in sorted(self.no_header)
        ]

    @property
    def ok(self) -> bool:
        """No problem found (:meth:`notes` do not count)."""
        return not self.warnings()


def bag_format(path: str | os.PathLike) -> tuple[Path, str]:
    """``(path to open, format)`` of a bag path; format is one of :data:`FORMATS`.

    A ROS 2 bag is its folder (with ``metadata.yaml``), or its ``.db3`` / ``.mcap`` file; a folder
    without ``metadata.yaml`` holding exactly one ``.db3`` or ``.mcap`` file is opened as that file.
    """
    p = Path(path)
    if not p.exists():
        raise InputFileError(f"bag {p} does not exist")
    if p.is_dir():
        meta = p / "metadata.yaml"
        if meta.is_file():
            text = meta.read_text(errors="replace")
            return p, "ros2-mcap" if "storage_identifier: mcap" in text else "ros2-sqlite3"
        files = sorted(p.glob("*.db3")) + sorted(p.glob("*.mcap"))
        if len(files) == 1:
            return bag_format(files[0])
        raise InputFileError(
            f"bag folder {p} has no metadata.yaml (expected a ROS 2 bag folder, "
            f"found {len(files)} .db3/.mcap files)"
        )
    suffix = p.suffix.lower()
    if suffix == ".bag":
        return p, "ros1"
    if suffix == ".db3":
        return p, "ros2-sqlite3"
    if suffix == ".mcap":
        return p, "ros2-mcap"
    raise InputFileError(f"bag {p}: expected a ROS 1 .bag file, a ROS 2 bag folder, a .db3 or a .mcap file")


def _open_reader(path: Path, fmt: str):
    from rosbags.highlevel import AnyReader

    reader = AnyReader([path], default_typestore=typestore(1 if fmt == "ros1" else 2))
    try:
        reader.open()
    except Exception as e:  # rosbags raises many kinds on damaged files (ReaderError, sqlite3, struct, ...)
        raise BagError(f"cannot read bag {path} ({fmt}): {type(e).__name__}: {e}") from None
    return reader


def _topics(reader) -> dict[str, TopicSummary]:
    return {name: TopicSummary(info.msgtype, int(info.msgcount)) for name, info in reader.topics.items()}


def format_topics(topics: dict[str, TopicSummary]) -> str:
    """The topics as an indented table (name, type, count)."""
    if not topics:
        return "  (no topics)"
    w = max(len(t) for t in topics)
    wt = max(len(info.msgtype or "?") for info in topics.values())
    return "\n".join(
        f"  {name:<{w}}  {info.msgtype or '?':<{wt}}  ({info.count} messages)"
        for name, info in sorted(topics.items())
    )


class BagSource:
    """An open bag: :attr:`topics`, :attr:`time_range`, :meth:`records`, :attr:`report`.

    Use :func:`open_bag` (a context manager). ``cloud_fields`` names extra PointCloud2 fields
    (e.g. ``("intensity",)``) decoded into ``CloudMap.meta["fields"]``.
    """

    def __init__(self, path: str | os.PathLike, cfg: BagConfig | None = None, cloud_fields: tuple = ()):
        self.cfg = cfg if cfg is not None else BagConfig()
        self.path, self.format = bag_format(path)
        self.cloud_fields = tuple(cloud_fields)
        self._reader = _open_reader(self.path, self.format)
        self.topics: dict[str, TopicSummary] = _topics(self._reader)
        self.report = BagReport(path=str(self.path))
        self.position: float = self.time_range[0]  #: bag time [s] of the last message read
        try:
            self._check_topics()
        except BagError:
            self.close()
            raise

    # ---------------------------------------------------------------- metadata
    @property
    def time_range(self) -> tuple[float, float]:
        """(start, end) bag (receive) time [s]."""
        r = self._reader
        if not r.message_count:
            return (0.0, 0.0)
        return (r.start_time / 1e9, r.end_time / 1e9)

    def required_topics(self) -> dict[str, tuple[str, tuple[str, ...]]]:
        """``{topic: (role, accepted types)}`` of the topics the configuration needs."""
        c = self.cfg
        req = {
            c.imu_topic: ("IMU (bag.imu_topic)", IMU_TYPES),
            c.cloud_topic: ("cloud map (bag.cloud_topic)", CLOUD_TYPES),
        }
        if c.pose_source == "tf":
            req[c.tf_topic] = ("pose via TF (bag.tf_topic, pose_source=tf)", TF_TYPES)
        else:
            req[c.odom_topic] = ("pose (bag.odom_topic, pose_source=odom)", ODOM_TYPES)
        if c.speed_source == "cmd_vel":
            req.setdefault(c.cmd_vel_topic, ("speed (bag.cmd_vel_topic, speed_source=cmd_vel)", TWIST_TYPES))
        else:
            req.setdefault(c.odom_topic, ("speed (bag.odom_topic, speed_source=odom)", ODOM_TYPES))
        return req

    def _check_topics(self) -> None:
        problems = []
        for topic, (role, types) in self.required_topics().items():
            info = self.topics.get(topic)
            if info is None:
                problems.append(f"missing topic {topic} for the {role}, expected type {' or '.join(types)}")
            elif info.msgtype not in types:
                problems.append(
                    f"topic {topic} ({role}) has type {info.msgtype}, expected {' or '.join(types)}"
                )
        for topic in (self.cfg.tf_topic, self.cfg.tf_static_topic):
            info = self.topics.get(topic)
            if info is not None and info.msgtype not in TF_TYPES:
                problems.append(f"topic {topic} has type {info.msgtype}, expected {' or '.join(TF_TYPES)}")
        if problems:
            raise BagError(
                f"bag {self.path}: "
                + "; ".join(problems)
                + f". The bag has these topics:\n{format_topics(self.topics)}\n"
                "Set the topic names in the config's bag: section."
            )

    # ---------------------------------------------------------------- context
    def close(self) -> None:
        if self._reader is not None and self._reader.stack is not None:
            self._reader.close()
        self._reader = None

    def __enter__(self) -> BagSource:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---------------------------------------------------------------- records
    def records(self, batch_imu: bool = False, max_batch: int = 1000) -> Iterator:
        """Time-ordered records of the run (see the module doc). Each call reads the bag again and
        starts a fresh :attr:`report`. With ``batch_imu`` consecutive IMU samples come as
        :class:`~roughsense.core.records.ImuBatch` (at most ``max_batch`` samples each)."""
        if self._reader is None:
            raise BagError(f"bag {self.path} is closed")
        self.report = BagReport(path=str(self.path))
        return _Replay(self, batch_imu, max_batch).run()


def open_bag(path: str | os.PathLike, cfg: BagConfig | None = None, cloud_fields: tuple = ()) -> BagSource:
    """Open a bag (ROS 1 ``.bag``, ROS 2 folder / ``.db3`` / ``.mcap``) for reading; a context manager."""
    return BagSource(path, cfg, cloud_fields)


_DECODE_ERRORS = (
    ValueError,
    TypeError,
    IndexError,
    KeyError,
    AttributeError,
    UnicodeDecodeError,
    struct.error,
    OverflowError,
    MemoryError,
)


class _Replay:
    """One pass over the bag: decode, resolve TF, check stamps, sort, emit."""

    def __init__(self, src: BagSource, batch_imu: bool, max_batch: int):
        self.src = src
        self.cfg = src.cfg
        self.rep = src.report
        self.batch_imu = batch_imu
        self.max_batch = max(1, int(max_batch))
        self.tree = TfTree()
        self.heap: list = []
        self.seq = 0
        self.max_seen = -(2**62)
        self.last_emitted = -(2**62)
        self.window = int(round(self.cfg.reorder_window * 1e9))
        self.prev_stamp: dict[str, int] = {}
        self.last_pose_t: int | None = None
        self.clouds_seen = 0
        self.clouds_out = 0
        self.pose_label = self.cfg.tf_topic if self.cfg.pose_source == "tf" else self.cfg.odom_topic
        self.imu_buf_t: list[float] = []
        self.imu_buf_a: list[tuple[float, float, float]] = []

    # -- stamps
    def _stamp(self, topic: str, msg, bag_ns: int) -> int:
        if self.cfg.stamp_source == "bag":
            return bag_ns
        hdr = getattr(msg, "header", None)
        if hdr is None:
            self.rep.no_header.add(topic)
            return bag_ns
        t = stamp_ns(hdr.stamp)
        if t == 0:
            BagReport._inc(self.rep.zero_stamps, topic)
            return bag_ns
        return t

    def _check_stream(self, label: str, t: int, jumps: bool) -> None:
        prev = self.prev_stamp.get(label)
        if prev is not None:
            if t < prev:
                BagReport._inc(self.rep.out_of_order, label)
                return
            if jumps and t - prev > self.cfg.max_time_jump * 1e9:
                self.rep.time_jumps.append((label, prev / 1e9, t / 1e9))
        self.prev_stamp[label] = t

    # -- main loop
    def run(self) -> Iterator:
        src, cfg = self.src, self.cfg
        reader = src._reader
        wanted = {cfg.imu_topic, cfg.cloud_topic, cfg.tf_topic, cfg.tf_static_topic}
        if cfg.pose_source == "odom" or cfg.speed_source == "odom":
            wanted.add(cfg.odom_topic)
        if cfg.speed_source == "cmd_vel":
            wanted.add(cfg.cmd_vel_topic)
        conns = [c for c in reader.connections if c.topic in wanted]
        it = reader.messages(connections=conns)
        while True:
            try:
                item = next(it)
            except StopIteration:
                break
            except Exception as e:  # a damaged chunk / page: keep what was read, report, stop
                self.rep.truncated = f"{type(e).__name__}: {e} (after bag time {src.position:.3f} s)"
                break
            conn, bag_ns, raw = item
            src.position = bag_ns / 1e9
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as e:  # noqa: BLE001 - AnyReaderError and whatever a garbage buffer raises
                self._corrupt(conn.topic, bag_ns, e)
                continue
            try:
                self._handle(conn.topic, msg, bag_ns)
            except PointCloudError as e:
                self._corrupt(conn.topic, bag_ns, e)
                continue
            except _DECODE_ERRORS as e:  # deserialised but inconsistent (e.g. garbage field values)
                self._corrupt(conn.topic, bag_ns, e)
                continue
            yield from self._drain(final=False)
        yield from self._drain(final=True)
        yield from self._flush_imu()
        if self.clouds_seen and not self.clouds_out and self.rep.clouds_unresolved:
            frames = ", ".join(f"'{f}'" for f in sorted(self.rep.clouds_unresolved))
            raise BagError(
                f"bag {src.path}: the clouds on {cfg.cloud_topic} are in frame {frames}, and no TF chain "
                f"from '{cfg.map_frame}' (bag.map_frame) to it was found on {cfg.tf_topic} / "
                f"{cfg.tf_static_topic}; TF frames in the bag: {', '.join(self.tree.frames()) or 'none'}"
            )

    def _corrupt(self, topic: str, bag_ns: int, e: Exception) -> None:
        BagReport._inc(self.rep.corrupt, topic)
        if len(self.rep.corrupt_examples) < 10:
            self.rep.corrupt_examples.append(
                f"{topic} at bag time {bag_ns / 1e9:.3f} s: {type(e).__name__}: {e}"
            )

    def _push(self, t_ns: int, rec) -> None:
        heapq.heappush(self.heap, (t_ns, self.seq, rec))
        self.seq += 1
        if t_ns > self.max_seen:
            self.max_seen = t_ns

    def _drain(self, final: bool) -> Iterator:
        limit = self.max_seen - self.window
        heap = self.heap
        while heap and (final or heap[0][0] <= limit):
            t_ns, _, rec = heapq.heappop(heap)
            if t_ns < self.last_emitted:
                if isinstance(rec, CloudMap):
                    self.rep.late_clouds += 1
                    meta = dict(rec.meta)
                    meta["late_stamp"] = t_ns / 1e9
                    rec = CloudMap(self.last_emitted / 1e9, rec.points, rec.frame, meta)
                    t_ns = self.last_emitted
                else:
                    BagReport._inc(self.rep.late_dropped, _topic_of(rec, self.cfg, self.pose_label))
                    continue
            self.last_emitted = t_ns
            if isinstance(rec, Pose):
                if self.last_pose_t is not None and t_ns - self.last_pose_t > self.cfg.max_pose_gap * 1e9:
                    self.rep.pose_gaps.append((self.last_pose_t / 1e9, t_ns / 1e9))
                self.last_pose_t = t_ns
            if isinstance(rec, CloudMap):
                self.clouds_out += 1
            BagReport._inc(self.rep.counts, type(rec).__name__)
            if self.batch_imu:
                if isinstance(rec, ImuSample):
                    self.imu_buf_t.append(rec.t)
                    self.imu_buf_a.append((rec.ax, rec.ay, rec.az))
                    if len(self.imu_buf_t) >= self.max_batch:
                        yield from self._flush_imu()
                    continue
                yield from self._flush_imu()
            yield rec

    def _flush_imu(self) -> Iterator:
        if self.imu_buf_t:
            batch = ImuBatch(
                np.array(self.imu_buf_t), np.array(self.imu_buf_a, dtype=np.float64).reshape(-1, 3)
            )
            self.imu_buf_t, self.imu_buf_a = [], []
            yield batch

    # -- per message
    def _handle(self, topic: str, msg, bag_ns: int) -> None:
        cfg = self.cfg
        if topic in (cfg.tf_topic, cfg.tf_static_topic):
            self._tf(topic, msg, bag_ns, static=(topic == cfg.tf_static_topic))
        if topic == cfg.imu_topic:
            a = msg.linear_acceleration
            ax, ay, az = float(a.x), float(a.y), float(a.z)
            if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)):
                BagReport._inc(self.rep.nonfinite, topic)
                return
            t = self._stamp(topic, msg, bag_ns)
            self._check_stream(topic, t, jumps=True)
            self._push(t, ImuSample(t / 1e9, ax, ay, az))
        elif topic == cfg.cloud_topic:
            self._cloud(topic, msg, bag_ns)
        if topic == cfg.odom_topic and (cfg.pose_source == "odom" or cfg.speed_source == "odom"):
            self._odom(topic, msg, bag_ns)
        if topic == cfg.cmd_vel_topic and cfg.speed_source == "cmd_vel":
            tw = getattr(msg, "twist", msg)  # TwistStamped or Twist
            v = abs(float(tw.linear.x))
            if not math.isfinite(v):
                BagReport._inc(self.rep.nonfinite, topic)
                return
            t = self._stamp(topic, msg, bag_ns)
            self._check_stream(topic, t, jumps=False)
            self._push(t, Speed(t / 1e9, v))

    def _tf(self, topic: str, msg, bag_ns: int, static: bool) -> None:
        cfg = self.cfg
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
            parent, child = _frame(ts.header.frame_id), _frame(ts.child_frame_id)
            t_ns = self._stamp(topic, ts, bag_ns)
            if not self.tree.set(parent, child, t, t_ns, static=static):
                BagReport._inc(self.rep.nonfinite, topic)
                continue
            updated[child] = t_ns
        if self.tree.reparented:
            self.rep.reparented.extend(self.tree.reparented)
            self.tree.reparented.clear()
        if static or cfg.pose_source != "tf" or not updated:
            return
        path = self.tree.path(cfg.map_frame, cfg.base_frame)
        if path is None:
            if cfg.base_frame in updated:
                self.rep.poses_unresolved += 1
            return
        chain = path[0] + path[1]
        trigger = next((c for c in chain if not self.tree.edges[c].static), None)
        if trigger is None or trigger not in updated:
            return
        T = self.tree.lookup(cfg.map_frame, cfg.base_frame)
        t_ns = updated[trigger]
        self._check_stream(self.pose_label, t_ns, jumps=True)
        self._push(t_ns, _pose(t_ns, T))

    def _odom(self, topic: str, msg, bag_ns: int) -> None:
        cfg = self.cfg
        t = self._stamp(topic, msg, bag_ns)
        if cfg.speed_source == "odom":
            lv = msg.twist.twist.linear
            v = math.sqrt(float(lv.x) ** 2 + float(lv.y) ** 2 + float(lv.z) ** 2)
            if math.isfinite(v):
                self._push(t, Speed(t / 1e9, v))
            else:
                BagReport._inc(self.rep.nonfinite, topic)
        if cfg.pose_source == "odom":
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            T_fc = (float(p.x), float(p.y), float(p.z), float(q.x), float(q.y), float(q.z), float(q.w))
            if not all(math.isfinite(c) for c in T_fc) or not any(T_fc[3:]):
                BagReport._inc(self.rep.nonfinite, topic)
                return
            parent = _frame(msg.header.frame_id) or cfg.map_frame
            child = _frame(msg.child_frame_id) or cfg.base_frame
            T_mp = self.tree.lookup(cfg.map_frame, parent)
            T_cb = self.tree.lookup(child, cfg.base_frame)
            if T_mp is None or T_cb is None:
                self.rep.poses_unresolved += 1
                return
            n = math.sqrt(sum(c * c for c in T_fc[3:]))
            T_fc = T_fc[:3] + tuple(c / n for c in T_fc[3:])
            self._check_stream(self.pose_label, t, jumps=True)
            self._push(t, _pose(t, compose(compose(T_mp, T_fc), T_cb)))

    def _cloud(self, topic: str, msg, bag_ns: int) -> None:
        cfg = self.cfg
        self.clouds_seen += 1
        t = self._stamp(topic, msg, bag_ns)
        cloud = decode_pointcloud2(
            msg, extra=self.src.cloud_fields, source=f"{topic} message at bag time {bag_ns / 1e9:.3f} s"
        )
        frame = _frame(cloud.frame_id) or cfg.map_frame
        pts = cloud.xyz
        if frame != cfg.map_frame:
            T = self.tree.lookup(cfg.map_frame, frame)
            if T is None:
                BagReport._inc(self.rep.clouds_unresolved, frame)
                return
            if T != IDENTITY:
                pts = apply(T, pts)
        self.rep.nan_points += cloud.n_dropped
        self._check_stream(topic, t, jumps=False)
        meta = {"topic": topic, "source_frame": frame, "n_total": cloud.n_total, "n_dropped": cloud.n_dropped}
        if cloud.fields:
            meta["fields"] = cloud.fields
        self._push(t, CloudMap(t / 1e9, pts, cfg.map_frame, meta))


def _frame(name: str) -> str:
    """Frame ids without a leading slash (ROS 1 bags often write '/map')."""
    return str(name).lstrip("/")


def _pose(t_ns: int, T) -> Pose:
    return Pose(t_ns / 1e9, T[0], T[1], T[2], T[3], T[4], T[5], T[6])


def _topic_of(rec, cfg: BagConfig, pose_label: str) -> str:
    if isinstance(rec, ImuSample):
        return cfg.imu_topic
    if isinstance(rec, Pose):
        return pose_label
    if isinstance(rec, Speed):
        return cfg.cmd_vel_topic if cfg.speed_source == "cmd_vel" else cfg.odom_topic
    return cfg.cloud_topic


# -------------------------------------------------------------------- info
@dataclass(frozen=True)
class BagInfo:
    """Summary of a bag: format, bag-time range [s], message count and a topics table."""

    path: str
    format: str
    start: float
    end: float
    message_count: int
    topics: dict

    @property
    def duration(self) -> float:
        return self.end - self.start

    def table(self):
        """Topics as a pandas DataFrame: topic, type, count, rate [Hz] (count / duration)."""
        import pandas as pd

        rows = [
            {
                "topic": name,
                "type": info.msgtype,
                "count": info.count,
                "rate_hz": (info.count / self.duration if self.duration > 0 else float("nan")),
            }
            for name, info in sorted(self.topics.items())
        ]
        return pd.DataFrame(rows, columns=["topic", "type", "count", "rate_hz"])

    def to_text(self) -> str:
        lines = [
            f"bag:       {self.path}",
            f"format:    {self.format}",
            f"start:     {self.start:.3f} s",
            f"end:       {self.end:.3f} s",
            f"duration:  {self.duration:.3f} s",
            f"messages:  {self.message_count}",
            "topics:",
        ]
        if not self.topics:
            lines.append("  (no topics)")
            return "\n".join(lines)
        tab = self.table()
        wt = max(len("topic"), *(len(t) for t in tab.topic))
        wy = max(len("type"), *(len(str(t)) for t in tab.type))
        lines.append(f"  {'topic':<{wt}}  {'type':<{wy}}  {'count':>8}  {'rate':>9}")
        for r in tab.itertuples():
            rate = f"{r.rate_hz:7.2f} Hz" if math.isfinite(r.rate_hz) else "        -"
            lines.append(f"  {r.topic:<{wt}}  {str(r.type):<{wy}}  {r.count:>8}  {rate}")
        return "\n".join(lines)


def bag_info(path: str | os.PathLike) -> BagInfo:
    """Topics (type, count), time range and format of a bag, without decoding messages."""
    p, fmt = bag_format(path)
    reader = _open_reader(p, fmt)
    try:
        topics = _topics(reader)
        n = int(reader.message_count)
        start, end = (reader.start_time / 1e9, reader.end_time / 1e9) if n else (0.0, 0.0)
    finally:
        reader.close()
    return BagInfo(str(p), fmt, start, end, n, topics)


__all__ = [
    "BagSource",
    "BagReport",
    "BagInfo",
    "TopicSummary",
    "open_bag",
    "bag_info",
    "bag_format",
    "format_topics",
    "FORMATS",
]
