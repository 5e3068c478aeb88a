"""The live node: DDS in, the online estimator, the corrected map out, with its latency.

:class:`LiveNode` joins a DDS domain, reads the configured ROS 2 topics
(:class:`~roughsense.live.source.LiveSource`: the bag replay's decoding on live messages), feeds
the records to the same :class:`~roughsense.core.estimator.Estimator` as ``roughsense run``, and
publishes the corrected map (:class:`MapPublisher`) as ``nav_msgs/msg/OccupancyGrid`` (one topic
per layer of ``live.occupancy_layers`` under ``live.topic_prefix``) and
``grid_map_msgs/msg/GridMap`` (``live.gridmap_topic``, the layers of ``live.gridmap_layers``),
and the Nav2 speed-filter mask of ``live.speed_mask_layer`` (``live.speed_mask_topic``, an
OccupancyGrid holding :func:`roughsense.io.export.nav2.speed_mask`, the values of ``export
--filter speed``) with its ``nav2_msgs/msg/CostmapFilterInfo`` (``live.filter_info_topic``: type,
mask topic, base, multiplier; what Nav2's ``costmap_filter_info_server`` publishes), built by
:mod:`roughsense.io.export.rosgrids`, all reliable and transient local (like Nav2's
``map_server``: a planner that starts later still gets the latest map). A map goes out after an
update, at most ``live.publish_rate`` times a second (an update that comes sooner waits for the
next slot), and once more when the node stops.

Latency of every update (:meth:`LiveNode.latency_table`), in wall-clock time [ms]:

- ``transport``: the publisher's write of the message that triggered it (a pose; the first
  update: a cloud) → our take of it (network, DDS, and waiting while the loop was busy);
- ``reorder``: take → fed to the estimator (the re-sorting window ``live.reorder_window`` across
  topics, and the messages decoded before it);
- ``update``: the estimator's update (observation, correction, prediction, map merge);
- ``publish_wait``: update done → map publication started (the rate limit);
- ``publish``: building, serialising and writing the OccupancyGrid, GridMap and mask messages;
- ``latency``: take → map written (message in → map out); ``latency_from_write`` adds transport.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from roughsense.config import Config
from roughsense.core.estimator import Estimator
from roughsense.io.export.nav2 import speed_mask
from roughsense.io.export.rosgrids import filter_info_msg, grid_values_msg, gridmap_msg, occupancy_grid_msg
from roughsense.io.ros.messages import typestore
from roughsense.live.dds import Participant, domain_id_of
from roughsense.live.source import LiveSource, Recorder, subscriptions
from roughsense.live.topics import profile

OCCUPANCY_TYPE = "nav_msgs/msg/OccupancyGrid"
GRIDMAP_TYPE = "grid_map_msgs/msg/GridMap"
FILTER_INFO_TYPE = "nav2_msgs/msg/CostmapFilterInfo"
#: the latency blocks of :meth:`LiveNode.timing_table`, in order
LATENCY_BLOCKS = (
    "transport",
    "reorder",
    "update",
    "publish_wait",
    "publish",
    "latency",
    "latency_from_write",
)


#: half-width [m] of the region published live when the global map is block-sparse
LIVE_SPARSE_RADIUS_M = 50.0


class MapPublisher:
    """The corrected map as OccupancyGrid and GridMap messages, and the Nav2 speed-filter mask
    with its CostmapFilterInfo (see the module doc)."""

    def __init__(self, dp: Participant, cfg: Config):
        lv = cfg.live
        self.ts = typestore(2)
        latched = profile("latched")
        prefix = lv.topic_prefix.rstrip("/")
        self.occupancy = {
            layer: dp.writer(f"{prefix}/{layer}", OCCUPANCY_TYPE, latched) for layer in lv.occupancy_layers
        }
        self.gridmap = dp.writer(lv.gridmap_topic, GRIDMAP_TYPE, latched) if lv.gridmap_topic else None
        self.gridmap_layers = list(lv.gridmap_layers)
        # the speed-filter mask (an OccupancyGrid, as export's mask file) and its filter info
        self.speed_mask = (
            dp.writer(lv.speed_mask_topic, OCCUPANCY_TYPE, latched) if lv.speed_mask_topic else None
        )
        self.filter_info = (
            dp.writer(lv.filter_info_topic, FILTER_INFO_TYPE, latched)
            if lv.speed_mask_topic and lv.filter_info_topic
            else None
        )
        self.mask_layer = lv.speed_mask_layer
        # speed limits checked by the live config like the export's (speed_mapping)
        self.speed = {"speed_min": lv.speed_min, "speed_max": lv.speed_max, "unit": lv.speed_unit}
        self.count = 0

    @property
    def writers(self) -> list:
        extra = (self.gridmap, self.speed_mask, self.filter_info)
        return [*self.occupancy.values(), *(w for w in extra if w is not None)]

    def topics(self) -> dict[str, str]:
        return {w.topic: w.msgtype for w in self.writers}

    def publish(self, costmap, stamp_ns: int) -> bool:
        """Publish ``costmap`` cut to its known area (as the run folder's ``costmap.npz``);
        False if nothing is known yet."""
        cm = costmap.cropped_to_known()
        if not cm.geometry.size:
            return False
        ts = self.ts
        for layer, w in self.occupancy.items():
            if layer in cm:
                msg, _ = occupancy_grid_msg(cm, layer, stamp_ns, ts=ts)
                w.write(ts.serialize_cdr(msg, OCCUPANCY_TYPE))
        if self.gridmap is not None:
            layers = [n for n in self.gridmap_layers if n in cm] or cm.names
            w = self.gridmap
            w.write(ts.serialize_cdr(gridmap_msg(cm, layers, stamp_ns, ts=ts), GRIDMAP_TYPE))
        if self.speed_mask is not None and self.mask_layer in cm:
            sm = speed_mask(cm, self.mask_layer, **self.speed)
            mask = grid_values_msg(cm, sm.mask, stamp_ns, ts=ts)
            self.speed_mask.write(ts.serialize_cdr(mask, OCCUPANCY_TYPE))
            if self.filter_info is not None:
                info = filter_info_msg(
                    sm.type, self.speed_mask.topic, sm.base, sm.multiplier, stamp_ns, cm.geometry.frame, ts=ts
                )
                self.filter_info.write(ts.serialize_cdr(info, FILTER_INFO_TYPE))
        self.count += 1
        return True

    def flush(self, timeout_s: float = 3.0) -> None:
        """Wait (up to ``timeout_s``) until the matched readers acknowledged the last maps."""
        from cyclonedds.util import duration

        for w in self.writers:
            try:
                w.writer.wait_for_acks(duration(seconds=timeout_s))
            except Exception:  # noqa: BLE001 - no reader, or a timeout: nothing more to do
                continue


def warm_up(cfg: Config, engine: str | None = None) -> float:
    """Run a throwaway estimator over a tiny synthetic run (a noisy plane, a few poses across
    cells, IMU samples) so that the compiled kernels are loaded before live data arrive (the
    first update otherwise pays for it while messages queue). Returns the seconds it took."""
    from roughsense.core.records import CloudMap, ImuBatch, Pose, Speed

    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    r = cfg.grid.resolution
    pts = np.c_[rng.uniform(-3 * r, 8 * r, (4000, 2)), rng.normal(0.0, 0.01, 4000)]
    est = Estimator(cfg, engine)
    rate = cfg.imu.sample_rate
    t = 0.0
    est.feed(CloudMap(0.0, pts))
    for k in range(6):
        est.feed(Speed(t, 0.3))
        ts = t + np.arange(int(rate * r / 0.3)) / rate
        est.feed(ImuBatch(ts, np.c_[rng.normal(0, 0.1, (ts.size, 2)), 9.81 + rng.normal(0, 0.5, ts.size)]))
        t = float(ts[-1]) + 1.0 / rate
        est.feed(Pose(t, (k + 0.5) * r, 0.5 * r, 0.0))
    return time.perf_counter() - t0


@dataclass
class _Pending:
    index: int
    t: float
    fed_ns: int
    done_ns: int


class LiveNode:
    """Subscribe, estimate, publish (see the module doc). :meth:`run` returns when ``stop`` is
    set or ``duration`` [s] passed after the first message; then :attr:`estimator` holds the
    run, :meth:`latency_table` its latencies and :meth:`report` the per-topic counts."""

    def __init__(
        self,
        cfg: Config,
        duration: float | None = None,
        record=None,
        engine: str | None = None,
        stop: threading.Event | None = None,
        spool=None,
    ):
        """``spool``: where the update and prediction logs stream to (a
        :class:`~roughsense.io.logspool.LogSpool`; memory stays flat over a long session), None
        keeps them in memory."""
        self.cfg = cfg
        self.stop = stop or threading.Event()
        self.warm_up_s = warm_up(cfg, engine)
        self.dp = Participant(domain_id_of(cfg.live.domain_id))
        try:
            self.publisher = MapPublisher(self.dp, cfg)
            latched = [c.topic for c in subscriptions(cfg) if c.qos.transient_local]
            self.recorder = Recorder(record, latched) if record else None
            self.source = LiveSource(
                self.dp, cfg, self.stop, duration, self.recorder, on_idle=self._publish_due
            )
        except BaseException:
            self.dp.close()
            raise
        self.estimator = Estimator(cfg, engine, spool=spool)
        self.estimator.observe_only = not self.source.has_cloud
        self.period_ns = int(1e9 / cfg.live.publish_rate)
        self._pending: list[_Pending] = []
        self._last_pub_ns = 0
        self._rows: list[dict] = []
        self.recorded = None
        self._counters: dict | None = None  # per-topic counts, kept when the participant is closed

    @property
    def domain_id(self) -> int:
        return self.dp.domain_id

    # ------------------------------------------------------------------ main loop
    def run(self) -> None:
        """Consume until stopped; the last map is published before returning. Exceptions of the
        estimator propagate (the caller writes what was done)."""
        est = self.estimator
        try:
            for rec in self.source.records(batch_imu=True):
                fed = time.time_ns()
                u = est.feed(rec)
                if u is not None:
                    self._pending.append(_Pending(u.index, u.t, fed, time.time_ns()))
                self._publish_due()
        finally:
            self._publish(force=True)

    def _publish_due(self) -> None:
        if self._pending and time.time_ns() - self._last_pub_ns >= self.period_ns:
            self._publish()

    def _publish(self, force: bool = False) -> None:
        if not self._pending and not (force and self.estimator.updates):
            return
        start = time.time_ns()
        pose = self.estimator.pose
        stamp = int(round(pose.t * 1e9)) if pose is not None else start
        cm = self.estimator.costmap
        if getattr(cm, "sparse", False) and pose is not None:
            # a block-sparse map (a drive too large for one grid): the blocks around the rover,
            # a rolling window of LIVE_SPARSE_RADIUS_M (what a planner's local costmap reads)
            r = LIVE_SPARSE_RADIUS_M
            g = cm.geometry
            x0, x1, y0, y1 = g.extent
            box = (max(pose.x - r, x0), max(pose.y - r, y0), min(pose.x + r, x1), min(pose.y + r, y1))
            cm = cm.read(bbox=box) if box[0] < box[2] and box[1] < box[3] else None
        ok = cm is not None and self.publisher.publish(cm, stamp)
        end = time.time_ns()
        if not ok:
            return
        self._last_pub_ns = end
        for p in self._pending:
            arr = self.source.arrival_of(p.t)
            src, took = arr if arr is not None else (np.nan, np.nan)
            self._rows.append(
                {
                    "update": p.index,
                    "t": p.t,
                    "transport_ms": (took - src) / 1e6,
                    "reorder_ms": (p.fed_ns - took) / 1e6,
                    "update_ms": (p.done_ns - p.fed_ns) / 1e6,
                    "publish_wait_ms": (start - p.done_ns) / 1e6,
                    "publish_ms": (end - start) / 1e6,
                    "latency_ms": (end - took) / 1e6,
                    "latency_from_write_ms": (end - src) / 1e6,
                }
            )
        self._pending = []

    def close(self) -> None:
        """Let the readers of the last map acknowledge it, finish the recording, leave the domain."""
        try:
            self.publisher.flush()
            self._counters = self.source.counters()
            if self.recorder is not None:
                self.recorded = self.recorder.close()
        finally:
            self.dp.close()

    # ------------------------------------------------------------------ reports
    def latency_table(self):
        """One row per published update: the blocks of the module doc [ms]."""
        import pandas as pd

        cols = ["update", "t", *(f"{b}_ms" for b in LATENCY_BLOCKS)]
        return pd.DataFrame(self._rows, columns=cols)

    def timing_table(self):
        """Per latency block: n, mean, median, p95, max [ms] (like the offline timing table)."""
        import pandas as pd

        lat = self.latency_table()
        rows = []
        for b in LATENCY_BLOCKS:
            v = lat[f"{b}_ms"].to_numpy(float) if len(lat) else np.zeros(0)
            v = v[np.isfinite(v)]
            rows.append(
                {
                    "block": b,
                    "n": int(v.size),
                    "mean_ms": float(v.mean()) if v.size else np.nan,
                    "median_ms": float(np.median(v)) if v.size else np.nan,
                    "p95_ms": float(np.percentile(v, 95)) if v.size else np.nan,
                    "max_ms": float(v.max()) if v.size else np.nan,
                }
            )
        return pd.DataFrame(rows)

    def report(self) -> dict:
        """What the run received and dropped, per topic and in total, and what it published."""
        topics = self._counters if self._counters is not None else self.source.counters()
        rep = self.source.report
        late = dict(rep.late_dropped)
        dds = sum(t["lost"] + t["rejected"] for t in topics.values())
        first = self.source.first_ns
        return {
            "domain_id": self.domain_id,
            "topics": topics,
            "published": {"maps": self.publisher.count, "topics": self.publisher.topics()},
            "dropped": {
                "dds": dds,
                "late": int(sum(late.values())),
                "late_by_topic": late,
                "imu_out_of_order": int(self.estimator.counts.get("imu_dropped", 0)),
                "imu_missing_from_stamps": int(self.source.imu_missing),
                "late_clouds_restamped": int(rep.late_clouds),
            },
            "incompatible_qos": {
                k: v["incompatible_qos"] for k, v in topics.items() if v["incompatible_qos"]
            },
            "seconds_of_data": (time.time_ns() - first) / 1e9 if first else 0.0,
            "warm_up_s": self.warm_up_s,
            "stopped_by": self.source.stopped_by,
            "recorded": str(self.recorded) if self.recorded else None,
        }


__all__ = [
    "LiveNode",
    "MapPublisher",
    "warm_up",
    "LATENCY_BLOCKS",
    "OCCUPANCY_TYPE",
    "GRIDMAP_TYPE",
    "FILTER_INFO_TYPE",
]
