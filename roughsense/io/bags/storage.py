"""Bag storage: format detection, opening, topics and :func:`bag_info`, without decoding messages.

One reader for every format, rosbags' ``AnyReader`` (its storage plug-ins do the format work):
ROS 1 ``.bag``, ROS 2 sqlite3 (a bag folder or its ``.db3``) and ROS 2 mcap (a folder or its
``.mcap``); an ``.mcap`` file of the ROS 1 profile (``mcap convert``, Foxglove) is read with the
``mcap`` library and rosbags' ROS 1 deserialiser instead (:mod:`.mcap_ros1`). A missing path raises :class:`~roughsense.errors.InputFileError`, an unreadable bag
:class:`~roughsense.errors.BagError`.
"""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roughsense.errors import BagError, InputFileError
from roughsense.io.error_text import error_text
from roughsense.io.ros.messages import typestore

#: Bag storage formats, by what :func:`bag_format` returns.
FORMATS = ("ros1", "ros2-sqlite3", "ros2-mcap", "ros1-mcap")


@dataclass(frozen=True)
class TopicSummary:
    """A topic of a bag: message type and message count; with :func:`bag_info` also its rate [Hz]
    (1 / median period of its header stamps, or of its record times without header), where the rate
    came from (``"header"`` / ``"bag"``), its frame ids and, for PointCloud2, the field table and
    the points per message."""

    msgtype: str | None
    count: int
    rate_hz: float = float("nan")
    rate_from: str = ""
    frames: tuple = ()
    fields: str = ""
    points: int | None = None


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
        from roughsense.io.bags.mcap_ros1 import mcap_profile

        return p, "ros1-mcap" if mcap_profile(p) == "ros1" else "ros2-mcap"
    raise InputFileError(f"bag {p}: expected a ROS 1 .bag file, a ROS 2 bag folder, a .db3 or a .mcap file")


def open_reader(path: Path, fmt: str):
    """An open rosbags ``AnyReader`` of a bag of format ``fmt`` (see :func:`bag_format`).

    Its ``messages()`` never raises on a damaged bag: it stops where the storage could not be read
    and appends the error (text) to ``reader.read_errors`` — every reader of the bag (the replay,
    the IMU-rate probe, the topic choice) gets what could be read, and the replay reports it."""
    if fmt == "ros1-mcap":
        from roughsense.io.bags.mcap_ros1 import Ros1McapReader

        return _guarded(Ros1McapReader(path))
    from rosbags.highlevel import AnyReader

    reader = AnyReader([path], default_typestore=typestore(1 if fmt == "ros1" else 2))
    try:
        reader.open()
        # what rosbags computes lazily from metadata.yaml (sums of its counts, the time span):
        # computed here, so that a damaged value is this one-line error, not a later traceback
        for name in ("topics", "message_count", "start_time", "end_time", "duration"):
            getattr(reader, name, None)
    except Exception as e:  # rosbags raises many kinds on damaged files (ReaderError, sqlite3, struct, ...)
        with contextlib.suppress(Exception):
            reader.close()
        raise BagError(f"cannot read bag {path} ({fmt}): {error_text(e)}") from None
    return _guarded(reader)


def _guarded(reader):
    """``reader`` with a ``messages()`` that stops (and notes the error in ``read_errors``) where
    the storage cannot be read instead of raising."""
    inner = reader.messages
    reader.read_errors = []

    def messages(*args, **kwargs):
        try:
            yield from inner(*args, **kwargs)
        except Exception as e:  # noqa: BLE001 - rosbags raises many kinds on a damaged chunk / page
            reader.read_errors.append(error_text(e))

    reader.messages = messages
    return reader


def topics_of(reader) -> dict[str, TopicSummary]:
    """``{topic: TopicSummary}`` of an open reader; a BagError naming the bag when its topic list
    cannot be made (rosbags adds up the per-file counts of metadata.yaml: a damaged count that is
    text was a TypeError traceback)."""
    try:
        return {name: TopicSummary(info.msgtype, int(info.msgcount)) for name, info in reader.topics.items()}
    except Exception as e:  # noqa: BLE001 - rosbags computes the list lazily from damaged metadata
        paths = getattr(reader, "paths", None) or [getattr(reader, "path", "?")]
        with contextlib.suppress(Exception):
            reader.close()
        raise BagError(
            f"cannot read bag {paths[0]}: its topic list could not be made (damaged metadata?): {error_text(e)}"
        ) from None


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
        """Topics as a pandas DataFrame: topic, type, count, rate [Hz] (1 / median period of the
        topic's own stamps), rate_from (header / bag), frames, fields (PointCloud2), points."""
        import pandas as pd

        cols = ["topic", "type", "count", "rate_hz", "rate_from", "frames", "fields", "points"]
        rows = [
            {
                "topic": name,
                "type": info.msgtype,
                "count": info.count,
                "rate_hz": info.rate_hz,
                "rate_from": info.rate_from,
                "frames": " ".join(info.frames),
                "fields": info.fields,
                "points": info.points,
            }
            for name, info in sorted(self.topics.items())
        ]
        return pd.DataFrame(rows, columns=cols)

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
        lines.append(f"  {'topic':<{wt}}  {'type':<{wy}}  {'count':>8}  {'rate':>10}  frames")
        for r in tab.itertuples():
            rate = f"{r.rate_hz:8.3g} Hz" if math.isfinite(r.rate_hz) else "         -"
            mark = "*" if r.rate_from == "bag" else " "
            lines.append(f"  {r.topic:<{wt}}  {r.type!s:<{wy}}  {r.count:>8}  {rate}{mark} {r.frames}")
        lines.append("  rate: 1 / median period of each topic's header stamps (* record times: no header)")
        for name, info in sorted(self.topics.items()):
            if info.fields:
                pts = f", {info.points} points per message" if info.points is not None else ""
                lines.append(f"{name} fields{pts}:\n    {info.fields}")
        return "\n".join(lines)


def _topic_details(reader, conns, max_messages: int) -> TopicSummary:
    """Rate, frames, field table of one topic from its first ``max_messages`` messages."""
    from roughsense.io.ros.messages import stamp_ns

    conn = conns[0]
    stamps: list[int] = []
    recv: list[int] = []
    frames: list[str] = []
    fields, points = "", None
    for i, (c, bag_ns, raw) in enumerate(reader.messages(connections=conns)):
        if i >= max_messages:
            break
        recv.append(bag_ns)
        try:
            msg = reader.deserialize(raw, c.msgtype)
        except Exception:  # noqa: BLE001 - an undecodable message: 'info --check' reports it
            continue
        hdr = getattr(msg, "header", None)
        if hdr is None and c.msgtype in ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage") and msg.transforms:
            hdr = msg.transforms[0].header
            for tr in msg.transforms:
                e = f"{tr.header.frame_id.lstrip('/')}->{tr.child_frame_id.lstrip('/')}"
                if e not in frames and len(frames) < 12:
                    frames.append(e)
        elif hdr is not None:
            f = str(hdr.frame_id).lstrip("/")
            child = getattr(msg, "child_frame_id", None)
            f = f"{f}->{str(child).lstrip('/')}" if child else f
            if f and f not in frames and len(frames) < 4:
                frames.append(f)
        if hdr is not None and stamp_ns(hdr.stamp):
            stamps.append(stamp_ns(hdr.stamp))
        if c.msgtype == "sensor_msgs/msg/PointCloud2" and not fields:
            from roughsense.io.ros.pointcloud2 import DATATYPE_NAMES

            fields = " ".join(
                f"{fl.name}@{fl.offset}:{DATATYPE_NAMES.get(int(fl.datatype), '?')}"
                + (f"x{fl.count}" if int(fl.count) != 1 else "")
                for fl in msg.fields
            ) + (
                f" | point_step {msg.point_step}, {msg.height}x{msg.width}"
                f"{', big-endian' if msg.is_bigendian else ''}"
            )
            points = int(msg.height) * int(msg.width)
    src, t = ("header", stamps) if len(stamps) >= 2 and len(stamps) >= 0.9 * len(recv) else ("bag", recv)
    d = np.diff(np.sort(np.asarray(t, dtype=np.int64)))
    d = d[d > 0]
    rate = 1e9 / float(np.median(d)) if d.size else float("nan")
    return TopicSummary(
        conn.msgtype,
        sum(int(getattr(c, "msgcount", 0)) for c in conns),
        rate,
        src,
        tuple(frames),
        fields,
        points,
    )


def bag_info(path: str | os.PathLike, max_messages: int = 1000) -> BagInfo:
    """Format, time range and topics of a bag: type, count and — from the first ``max_messages``
    messages of each topic — its rate (1 / median period of its header stamps; record times for
    messages without header), frame ids, and for PointCloud2 the field table and point count."""
    p, fmt = bag_format(path)
    reader = open_reader(p, fmt)
    try:
        topics = topics_of(reader)
        by_topic: dict = {}
        for c in reader.connections:
            by_topic.setdefault(c.topic, []).append(c)
        for name, conns in by_topic.items():
            try:
                topics[name] = _topic_details(reader, conns, max_messages)
            except Exception:  # noqa: BLE001 - a damaged topic: keep its type and count
                continue
        n = int(reader.message_count)
        start, end = (reader.start_time / 1e9, reader.end_time / 1e9) if n else (0.0, 0.0)
    finally:
        reader.close()
    return BagInfo(str(p), fmt, start, end, n, topics)


__all__ = [
    "FORMATS",
    "TopicSummary",
    "BagInfo",
    "bag_format",
    "open_reader",
    "topics_of",
    "format_topics",
    "bag_info",
]
