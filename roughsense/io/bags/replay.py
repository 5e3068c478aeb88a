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

import numpy as np

from roughsense.config import BagConfig
from roughsense.core.records import CloudMap, ImuBatch, ImuSample, Pose, Speed
from roughsense.errors import BagError, PointCloudError
from roughsense.io.bags.adapters import ADAPTERS, msgtypes
from roughsense.io.bags.fastcdr import IMU, imu_decoder
from roughsense.io.bags.fasttf import TF, tf_decoder
from roughsense.io.bags.report import BagReport, tally
from roughsense.io.bags.scans import ScanIngest
from roughsense.io.bags.storage import TopicSummary, bag_format, open_reader, topics_of
from roughsense.io.bags.topics import TopicPlan, resolve
from roughsense.io.error_text import error_text
from roughsense.io.ros.messages import stamp_ns
from roughsense.io.ros.tf_tree import TfTree

IMU_TYPES = msgtypes("imu")
CLOUD_TYPES = msgtypes("cloud")
TF_TYPES = msgtypes("tf")
ODOM_TYPES = msgtypes("odom")
TWIST_TYPES = msgtypes("twist")


class BagSource:
    """An open bag: :attr:`topics`, :attr:`time_range`, :meth:`records`, :attr:`report`.

    Use :func:`open_bag` (a context manager). ``cloud_fields`` names extra PointCloud2 fields
    (e.g. ``("intensity",)``) decoded into ``CloudMap.meta["fields"]``. ``need``: the roles that
    must be found (:func:`roughsense.io.bags.topics.resolve`); :attr:`cfg` is the configuration
    as resolved for this bag (topics found, sources and frames chosen: :attr:`plan` says which),
    :attr:`has_cloud` whether it has a cloud topic at all.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        cfg: BagConfig | None = None,
        cloud_fields: tuple = (),
        need: tuple[str, ...] = ("imu", "pose", "speed", "cloud"),
    ):
        self.cfg = cfg if cfg is not None else BagConfig()
        self.need = tuple(need)
        self.plan = TopicPlan(self.cfg)
        self.path, self.format = bag_format(path)
        self.cloud_fields = tuple(cloud_fields)
        self._reader = open_reader(self.path, self.format)
        self.topics: dict[str, TopicSummary] = topics_of(self._reader)
        self.report = BagReport(path=str(self.path))
        self.position: float = self.time_range[0]  #: bag time [s] of the last message read
        try:
            self._check_topics()
        except BagError:
            self.close()
            raise
        except Exception as e:  # noqa: BLE001 - a damaged bag read while choosing topics (peeking messages)
            self.close()
            raise BagError(f"cannot read bag {self.path} ({self.format}): {error_text(e)}") from None

    # ---------------------------------------------------------------- metadata
    @property
    def time_range(self) -> tuple[float, float]:
        """(start, end) bag (receive) time [s]."""
        r = self._reader
        if not r.message_count:
            return (0.0, 0.0)
        return (r.start_time / 1e9, r.end_time / 1e9)

    @property
    def has_cloud(self) -> bool:
        """The bag has a cloud topic (map or scans); without one a run is IMU-only."""
        return self.plan.has_cloud

    def _check_topics(self) -> None:
        self.plan = resolve(self.topics, self.cfg, str(self.path), self._reader, self.need)
        self.cfg = self.plan.cfg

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
        self.report = BagReport(path=str(self.path), chosen=list(self.plan.notes))
        return Replay(self, batch_imu, max_batch).run()


def open_bag(
    path: str | os.PathLike,
    cfg: BagConfig | None = None,
    cloud_fields: tuple = (),
    need: tuple[str, ...] = ("imu", "pose", "speed", "cloud"),
) -> BagSource:
    """Open a bag (ROS 1 ``.bag``, ROS 2 folder / ``.db3`` / ``.mcap``) for reading; a context manager."""
    return BagSource(path, cfg, cloud_fields, need)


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


class Replay:
    """One pass over the bag: decode (the handlers of :data:`~roughsense.io.bags.adapters.ADAPTERS`),
    check stamps, sort within the window, emit. Handlers call :meth:`stamp`, :meth:`check_stream`
    and :meth:`push`, and use :attr:`tree`, :attr:`cfg`, :attr:`report` and :attr:`cloud_fields`."""

    def __init__(self, src: BagSource, batch_imu: bool, max_batch: int):
        self.src = src
        self.cfg = src.cfg
        self.report = src.report
        self.cloud_fields = src.cloud_fields
        self.batch_imu = batch_imu
        self.max_batch = max(1, int(max_batch))
        self.tree = TfTree(self.cfg.tf_buffer)
        self.scans = ScanIngest(self)
        self.odom_frames: set[str] = set()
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
        self.superseded = 0  #: map clouds not passed on (bag.skip_superseded_clouds)

    # -- stamps
    def stamp(self, topic: str, msg, bag_ns: int) -> int:
        """The time [ns] of a message: its header stamp, else (no header, zero stamp, or
        ``stamp_source = "bag"``) the bag time; the report notes which."""
        if self.cfg.stamp_source == "bag":
            return bag_ns
        hdr = getattr(msg, "header", None)
        if hdr is None:
            self.report.no_header.add(topic)
            return bag_ns
        t = stamp_ns(hdr.stamp)
        if t == 0:
            tally(self.report.zero_stamps, topic)
            return bag_ns
        return t

    def check_stream(self, label: str, t: int, jumps: bool) -> None:
        """Count an out-of-order stamp of stream ``label``, or (``jumps``) note a time jump."""
        prev = self.prev_stamp.get(label)
        if prev is not None:
            if t < prev:
                tally(self.report.out_of_order, label)
                return
            if jumps and t - prev > self.cfg.max_time_jump * 1e9:
                self.report.time_jumps.append((label, prev / 1e9, t / 1e9))
        self.prev_stamp[label] = t

    # -- main loop
    def run(self) -> Iterator:
        if self.cfg.skip_superseded_clouds:
            return self._skip_superseded(self._run())
        return self._run()

    def _run(self) -> Iterator:
        src, cfg = self.src, self.cfg
        reader = src._reader
        wanted = {cfg.imu_topic, cfg.tf_topic, cfg.tf_static_topic}
        if src.has_cloud:
            wanted.add(cfg.cloud_topic)
        if cfg.pose_source == "odom" or cfg.speed_source == "odom":
            wanted.add(cfg.odom_topic)
        if cfg.speed_source == "cmd_vel":
            wanted.add(cfg.cmd_vel_topic)
        if cfg.speed_source == "joint_states":
            wanted.add(cfg.joint_states_topic)
        conns = [c for c in reader.connections if c.topic in wanted]
        rep = self.report
        rep.cloud_topic = cfg.cloud_topic if src.has_cloud else ""
        for c in conns:
            tally(rep.expected, c.topic, int(getattr(c, "msgcount", 0) or 0))
        first: float | None = None
        errors = getattr(reader, "read_errors", [])
        n_errors = len(errors)
        it = reader.messages(connections=conns)
        # the two most frequent messages read by a few struct calls (None: through rosbags)
        fast = {t: f for t, f in ((IMU, imu_decoder(reader)), (TF, tf_decoder(reader))) if f is not None}
        heap, window = self.heap, self.window
        imu_fast = fast.get(IMU)
        while True:
            try:
                item = next(it)
            except StopIteration:
                if len(errors) > n_errors:  # the guarded reader stopped on a damaged chunk / page
                    self.report.truncated = f"{errors[n_errors]} (after bag time {src.position:.3f} s)"
                elif missing := sum(rep.skipped().values()):  # it ended quietly short of its index
                    self.report.truncated = (
                        f"the reader ended {missing} message(s) short of the bag's index, without an "
                        f"error (damaged data?) (after bag time {src.position:.3f} s)"
                    )
                break
            except Exception as e:  # a damaged chunk / page: keep what was read, report, stop
                self.report.truncated = f"{error_text(e)} (after bag time {src.position:.3f} s)"
                break
            conn, bag_ns, raw = item
            src.position = bag_ns / 1e9
            if first is None:
                first = src.position
            rep.span = (first, max(src.position, rep.span[1] if rep.span else src.position))
            tally(rep.read, conn.topic)
            try:
                dec = fast.get(conn.msgtype)
                msg = dec(raw) if dec is not None else None
                if msg is None:
                    msg = reader.deserialize(raw, conn.msgtype)
                elif dec is imu_fast:
                    self._imu(conn.topic, msg, bag_ns)
                    msg = None  # queued
            except Exception as e:  # noqa: BLE001 - AnyReaderError and whatever a garbage buffer raises
                self._corrupt(conn.topic, bag_ns, e)
                continue
            if msg is None:  # an IMU sample of the fast path, queued by _imu
                if heap and heap[0][0] <= self.max_seen - window:
                    yield from self._drain(final=False)
                continue
            adapter = ADAPTERS.get(conn.msgtype)
            if adapter is None:  # a wanted topic always has a checked type; nothing to adapt otherwise
                continue
            try:
                adapter.handle(self, conn.topic, msg, bag_ns)
            except PointCloudError as e:
                self._corrupt(conn.topic, bag_ns, e)
                continue
            except _DECODE_ERRORS as e:  # deserialised but inconsistent (e.g. garbage field values)
                self._corrupt(conn.topic, bag_ns, e)
                continue
            if heap and heap[0][0] <= self.max_seen - window:  # something to emit
                yield from self._drain(final=False)
        self.scans.poll(int(src.position * 1e9), final=True)
        yield from self._drain(final=True)
        yield from self._flush_imu()
        if self.clouds_seen and not self.clouds_out and self.report.clouds_unresolved:
            frames = ", ".join(f"'{f}'" for f in sorted(self.report.clouds_unresolved))
            raise BagError(
                f"bag {src.path}: the clouds on {cfg.cloud_topic} are in frame {frames}, and no TF chain "
                f"from '{cfg.map_frame}' (bag.map_frame) to it was found on {cfg.tf_topic} / "
                f"{cfg.tf_static_topic}; TF frames in the bag: {', '.join(self.tree.frames()) or 'none'}"
            )

    def _imu(self, topic: str, msg, bag_ns: int) -> None:
        """:func:`~roughsense.io.bags.adapters.on_imu` for a message of the fast IMU decoder (its
        values are floats already), queueing a plain ``(t [s], ax, ay, az)`` tuple: made an
        :class:`ImuSample` only if emitted one by one (``batch_imu`` off)."""
        a = msg.linear_acceleration
        ax, ay, az = a.x, a.y, a.z
        if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)):
            tally(self.report.nonfinite, topic)
            return
        t = self.stamp(topic, msg, bag_ns)
        self.check_stream(topic, t, jumps=True)
        heapq.heappush(self.heap, (t, self.seq, (t / 1e9, ax, ay, az)))
        self.seq += 1
        if t > self.max_seen:
            self.max_seen = t

    def _corrupt(self, topic: str, bag_ns: int, e: Exception) -> None:
        tally(self.report.corrupt, topic)
        if len(self.report.corrupt_examples) < 10:
            self.report.corrupt_examples.append(f"{topic} at bag time {bag_ns / 1e9:.3f} s: {error_text(e)}")

    def push(self, t_ns: int, rec) -> None:
        """Queue a record of time ``t_ns`` for emission in time order."""
        if isinstance(rec, CloudMap) and self.cfg.max_extent > 0 and len(rec):
            rec = self._near(rec)
        heapq.heappush(self.heap, (t_ns, self.seq, rec))
        self.seq += 1
        if t_ns > self.max_seen:
            self.max_seen = t_ns

    def _near(self, rec: CloudMap) -> CloudMap:
        """``rec`` without the points farther than ``bag.max_extent`` (x, y) from its median,
        counted in the report (non-finite points are dropped by the decoder already)."""
        from roughsense.core.kernels.binning import xy_extent

        pts = rec.points
        xy = pts[:, :2]
        if pts.dtype == np.float64 and pts.flags.c_contiguous and pts.ndim == 2 and pts.shape[1] == 3:
            x0, y0, x1, y1, bad = xy_extent(pts)  # one pass (the decoder's points are finite)
        else:
            x0, y0, x1, y1, bad = pts[:, 0].min(), pts[:, 1].min(), pts[:, 0].max(), pts[:, 1].max(), True
        if not bad and max(float(x1 - x0), float(y1 - y0)) <= self.cfg.max_extent:
            # the median lies in [lo, hi]: no point is farther from it than the cloud's extent
            # (rounding is monotonic, so the computed distances are no larger either)
            return rec
        med = np.median(xy, axis=0)
        d = np.abs(xy - med).max(axis=1)
        far = ~(d <= self.cfg.max_extent)
        if not far.any():
            return rec
        n = int(far.sum())
        if not self.report.far_points:
            fx, fy = (float(v) for v in xy[np.argmax(far)])
            self.report.far_example = f"first: ({fx:.6g}, {fy:.6g}) in the cloud at {rec.t:.3f} s, median ({med[0]:.1f}, {med[1]:.1f})"
        self.report.far_points += n
        return CloudMap(rec.t, rec.points[~far], rec.frame, rec.meta)

    def _drain(self, final: bool) -> Iterator:
        limit = self.max_seen - self.window
        heap = self.heap
        while heap and (final or heap[0][0] <= limit):
            t_ns, _, rec = heapq.heappop(heap)
            if t_ns < self.last_emitted:
                if isinstance(rec, CloudMap):
                    self.report.late_clouds += 1
                    meta = dict(rec.meta)
                    meta["late_stamp"] = t_ns / 1e9
                    rec = CloudMap(self.last_emitted / 1e9, rec.points, rec.frame, meta)
                    t_ns = self.last_emitted
                else:
                    tally(self.report.late_dropped, _topic_of(rec, self.cfg, self.pose_label))
                    continue
            self.last_emitted = t_ns
            if type(rec) is tuple:  # an IMU sample of the fast path (_imu): the most frequent
                tally(self.report.counts, "ImuSample")
                if not self.batch_imu:
                    yield ImuSample(*rec)
                    continue
                self.imu_buf_t.append(rec[0])
                self.imu_buf_a.append(rec[1:])
                if len(self.imu_buf_t) >= self.max_batch:
                    yield from self._flush_imu()
                continue
            if self.batch_imu and type(rec) is ImuSample:
                tally(self.report.counts, "ImuSample")
                self.imu_buf_t.append(rec.t)
                self.imu_buf_a.append((rec.ax, rec.ay, rec.az))
                if len(self.imu_buf_t) >= self.max_batch:
                    yield from self._flush_imu()
                continue
            if isinstance(rec, Pose):
                if self.last_pose_t is not None and t_ns - self.last_pose_t > self.cfg.max_pose_gap * 1e9:
                    self.report.pose_gaps.append((self.last_pose_t / 1e9, t_ns / 1e9))
                self.last_pose_t = t_ns
            if isinstance(rec, CloudMap):
                self.clouds_out += 1
            tally(self.report.counts, type(rec).__name__)
            if self.batch_imu:
                if isinstance(rec, ImuSample):
                    self.imu_buf_t.append(rec.t)
                    self.imu_buf_a.append((rec.ax, rec.ay, rec.az))
                    if len(self.imu_buf_t) >= self.max_batch:
                        yield from self._flush_imu()
                    continue
                yield from self._flush_imu()
            yield rec

    def _skip_superseded(self, stream: Iterator) -> Iterator:
        """``stream`` without the map clouds replaced by a newer one before the next pose
        (``bag.skip_superseded_clouds``): the estimator only uses a map at a pose (and only the
        first map, passed on at once, can trigger an update by itself), so these would be binned
        and replaced unused. A cloud waits, with the records after it, until a pose (then all go
        out, in time order) or a newer cloud (then it is dropped) comes."""
        held: CloudMap | None = None
        after: list = []
        first = True
        for rec in stream:
            if isinstance(rec, CloudMap):
                if first:
                    first = False
                    yield rec
                    continue
                if held is not None:
                    self.superseded += 1
                    self.report.counts["CloudMap"] -= 1
                    yield from after
                held, after = rec, []
            elif held is None:
                yield rec
            elif isinstance(rec, Pose):
                yield held
                yield from after
                yield rec
                held, after = None, []
            else:
                after.append(rec)
        if held is not None:
            yield held
            yield from after
        if self.superseded:
            self.report.chosen.append(
                f"{self.superseded} map cloud(s) on {self.cfg.cloud_topic} replaced by a newer one before the "
                "next pose were not passed on (bag.skip_superseded_clouds)"
            )

    def _flush_imu(self) -> Iterator:
        if self.imu_buf_t:
            batch = ImuBatch(
                np.array(self.imu_buf_t), np.array(self.imu_buf_a, dtype=np.float64).reshape(-1, 3)
            )
            self.imu_buf_t, self.imu_buf_a = [], []
            yield batch


def _topic_of(rec, cfg: BagConfig, pose_label: str) -> str:
    if isinstance(rec, (ImuSample, tuple)):
        return cfg.imu_topic
    if isinstance(rec, Pose):
        return pose_label
    if isinstance(rec, Speed):
        return {"cmd_vel": cfg.cmd_vel_topic, "joint_states": cfg.joint_states_topic}.get(
            cfg.speed_source, cfg.odom_topic
        )
    return cfg.cloud_topic


__all__ = [
    "BagSource",
    "Replay",
    "open_bag",
    "IMU_TYPES",
    "CLOUD_TYPES",
    "TF_TYPES",
    "ODOM_TYPES",
    "TWIST_TYPES",
]
