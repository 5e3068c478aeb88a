"""Bag storage: format detection, opening, topics and :func:`bag_info`, without decoding messages.

One reader for every format, rosbags' ``AnyReader`` (its storage plug-ins do the format work):
ROS 1 ``.bag``, ROS 2 sqlite3 (a bag folder or its ``.db3``) and ROS 2 mcap (a folder or its
``.mcap``). A missing path raises :class:`~roughsense.errors.InputFileError`, an unreadable bag
:class:`~roughsense.errors.BagError`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from roughsense.errors import BagError, InputFileError
from roughsense.io.ros.messages import typestore

#: Bag storage formats, by what :func:`bag_format` returns.
FORMATS = ("ros1", "ros2-sqlite3", "ros2-mcap")


@dataclass(frozen=True)
class TopicSummary:
    """A topic of a bag: message type and message count."""

    msgtype: str | None
    count: int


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


def open_reader(path: Path, fmt: str):
    """An open rosbags ``AnyReader`` of a bag of format ``fmt`` (see :func:`bag_format`)."""
    from rosbags.highlevel import AnyReader

    reader = AnyReader([path], default_typestore=typestore(1 if fmt == "ros1" else 2))
    try:
        reader.open()
    except Exception as e:  # rosbags raises many kinds on damaged files (ReaderError, sqlite3, struct, ...)
        raise BagError(f"cannot read bag {path} ({fmt}): {type(e).__name__}: {e}") from None
    return reader


def topics_of(reader) -> dict[str, TopicSummary]:
    """``{topic: TopicSummary}`` of an open reader."""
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
            lines.append(f"  {r.topic:<{wt}}  {r.type!s:<{wy}}  {r.count:>8}  {rate}")
        return "\n".join(lines)


def bag_info(path: str | os.PathLike) -> BagInfo:
    """Topics (type, count), time range and format of a bag, without decoding messages."""
    p, fmt = bag_format(path)
    reader = open_reader(p, fmt)
    try:
        topics = topics_of(reader)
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
