"""ROS 1-profile MCAP files (``mcap convert`` of a ``.bag``, Foxglove exports), which rosbags refuses
("Profile is not ros2").

:class:`Ros1McapReader` reads them with the ``mcap`` library (chunked or not, zstd / lz4 /
uncompressed, with or without a summary section) and decodes each message with rosbags' ROS 1
deserialiser, the message types registered from the file's own ``ros1msg`` schemas. It offers
the part of rosbags' ``AnyReader`` interface the bag readers use (``connections``, ``topics``,
``message_count``, ``start_time``, ``end_time``, ``messages(connections=...)``, ``deserialize``,
``close``), so a ROS 1 MCAP is read like any other bag. :func:`mcap_profile` reads the profile of
an MCAP file's header; :func:`write_ros1_mcap` writes one (as ``mcap convert`` does: chunked,
zstd-compressed, one ``ros1msg`` schema per type, message encoding ``ros1``).
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

from roughsense.errors import BagError
from roughsense.io.error_text import error_text

MAGIC = b"\x89MCAP0\r\n"


def mcap_profile(path: str | os.PathLike) -> str:
    """The profile of an MCAP file's header record ("ros1", "ros2", ...); "" if unreadable."""
    try:
        with open(path, "rb") as f:
            head = f.read(8 + 1 + 8 + 4 + 64)
    except OSError:
        return ""
    if len(head) < 21 or head[:8] != MAGIC or head[8] != 0x01:
        return ""
    (n,) = struct.unpack_from("<I", head, 17)
    return head[21 : 21 + n].decode("utf-8", "replace")


def ros2_name(name: str) -> str:
    """``sensor_msgs/Imu`` -> ``sensor_msgs/msg/Imu`` (rosbags' names)."""
    parts = name.split("/")
    return name if len(parts) != 2 else f"{parts[0]}/msg/{parts[1]}"


@dataclass(frozen=True)
class McapConnection:
    """A channel of the file, as rosbags' ``Connection`` (the fields the readers use)."""

    id: int
    topic: str
    msgtype: str
    msgcount: int


class Ros1McapReader:
    """A ROS 1-profile MCAP file, read like rosbags' ``AnyReader`` (see the module doc)."""

    def __init__(self, path: str | os.PathLike):
        from mcap.reader import make_reader
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self.path = Path(path)
        self._f = open(self.path, "rb")  # noqa: SIM115 - closed by close()
        self.stack: object | None = self._f
        try:
            self._r = make_reader(self._f)
            summary = self._r.get_summary()
            if summary is None or not summary.channels:
                schemas, channels, counts, t0, t1 = self._scan()
            else:
                schemas, channels = summary.schemas, summary.channels
                st = summary.statistics
                counts = dict(st.channel_message_counts) if st else {}
                t0, t1 = (st.message_start_time, st.message_end_time) if st else (0, 0)
                if st is None:
                    _, _, counts, t0, t1 = self._scan()
        except Exception as e:  # mcap raises many kinds on damaged files
            self._f.close()
            raise BagError(f"cannot read bag {self.path} (ros1-mcap): {error_text(e)}") from None
        self.ts = get_typestore(Stores.ROS1_NOETIC)
        types: dict = {}
        for sc in schemas.values():
            if sc.encoding != "ros1msg":
                continue
            try:
                found = get_types_from_msg(sc.data.decode("utf-8"), ros2_name(sc.name))
            except Exception:  # noqa: BLE001 - a schema rosbags cannot parse: its messages fail to decode
                continue
            types.update({k: v for k, v in found.items() if k not in self.ts.fielddefs})
        if types:
            self.ts.register(types)
        self.connections: list[McapConnection] = []
        self._by_id: dict[int, McapConnection] = {}
        for cid, ch in sorted(channels.items()):
            sc = schemas.get(ch.schema_id)
            if ch.message_encoding != "ros1" or sc is None:
                continue
            c = McapConnection(cid, ch.topic, ros2_name(sc.name), int(counts.get(cid, 0)))
            self.connections.append(c)
            self._by_id[cid] = c
        self.message_count = sum(c.msgcount for c in self.connections)
        self.start_time, self.end_time = int(t0), int(t1)

    def _scan(self):
        """Schemas, channels, counts and time range by reading every message (no summary)."""
        schemas: dict = {}
        channels: dict = {}
        counts: dict = {}
        t0, t1 = 2**63 - 1, 0
        for sc, ch, m in self._r.iter_messages(log_time_order=False):
            if sc is not None:
                schemas[sc.id] = sc
            channels[ch.id] = ch
            counts[ch.id] = counts.get(ch.id, 0) + 1
            t0, t1 = min(t0, m.log_time), max(t1, m.log_time)
        return schemas, channels, counts, (t0 if counts else 0), t1

    @property
    def topics(self) -> dict:
        """``{topic: McapConnection}`` (``msgtype``, ``msgcount``), like ``AnyReader.topics``."""
        return {c.topic: c for c in self.connections}

    def messages(self, connections=None):
        """``(connection, log time [ns], raw bytes)`` in log-time order."""
        conns = self.connections if connections is None else list(connections)
        ids = {c.id for c in conns}
        topics = sorted({c.topic for c in conns})
        if not topics:
            return
        for _, ch, m in self._r.iter_messages(topics=topics, log_time_order=True):
            if ch.id in ids:
                yield self._by_id[ch.id], int(m.log_time), m.data

    def deserialize(self, raw: bytes, msgtype: str):
        return self.ts.deserialize_ros1(raw, msgtype)

    def close(self) -> None:
        if self.stack is not None:
            self._f.close()
            self.stack = None


def write_ros1_mcap(path: str | os.PathLike, messages, compression: str = "zstd") -> Path:
    """Write :class:`~roughsense.io.bags.writer.BagMessage` objects of the ROS 1 typestore as a
    ROS 1-profile MCAP file (chunked, ``compression`` "zstd", "lz4" or "none"). Returns the path."""
    from mcap.writer import CompressionType, Writer

    from roughsense.io.ros.messages import typestore

    ts = typestore(1)
    p = Path(path)
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[
        compression
    ]
    with open(p, "wb") as f:
        w = Writer(f, compression=comp)
        w.start(profile="ros1", library="roughsense")
        schema_ids: dict[str, int] = {}
        chans: dict[tuple[str, str], int] = {}
        for m in messages:
            key = (m.topic, m.msgtype)
            if key not in chans:
                if m.msgtype not in schema_ids:
                    text, _ = ts.generate_msgdef(m.msgtype, ros_version=1)
                    name = m.msgtype.replace("/msg/", "/")
                    schema_ids[m.msgtype] = w.register_schema(name, "ros1msg", text.encode())
                chans[key] = w.register_channel(m.topic, "ros1", schema_ids[m.msgtype])
            data = m.msg if isinstance(m.msg, (bytes, bytearray)) else ts.serialize_ros1(m.msg, m.msgtype)
            w.add_message(chans[key], log_time=int(m.t_ns), data=bytes(data), publish_time=int(m.t_ns))
        w.finish()
    return p


__all__ = ["Ros1McapReader", "McapConnection", "mcap_profile", "write_ros1_mcap", "ros2_name"]
