"""ROS bags without ROS: read a rover run as typed records, inspect a bag, write one.

=================  ===========================================================================
module             job
=================  ===========================================================================
:mod:`.storage`    format detection (ROS 1 ``.bag``, ROS 2 sqlite3 folder / ``.db3``, mcap),
                   opening (rosbags ``AnyReader``), topics, :func:`bag_info`
:mod:`.replay`     the replay policy: stamps, re-sorting window, late records, time jumps,
                   pose gaps → the time-ordered records of :mod:`roughsense.core.records`
:mod:`.adapters`   ``{msgtype: handler}``: what each ROS message type becomes
:mod:`.report`     :class:`BagReport`, the problems that do not stop a run
:mod:`.writer`     the bag writer (records → messages → ROS 1 / ROS 2 sqlite3 / mcap bag)
=================  ===========================================================================

    >>> with open_bag("run.mcap", cfg.bag) as bag:
    ...     for rec in bag.records(batch_imu=True):
    ...         estimator.feed(rec)
    >>> print(bag_info("run.mcap").to_text())
    >>> write_bag("out/run", records, cfg.bag, fmt="ros2-mcap")
"""

from roughsense.io.bags.adapters import ADAPTERS
from roughsense.io.bags.replay import BagSource, open_bag
from roughsense.io.bags.report import BagReport
from roughsense.io.bags.storage import FORMATS, BagInfo, TopicSummary, bag_format, bag_info, format_topics
from roughsense.io.bags.writer import (
    WRITE_FORMATS,
    BagMessage,
    ros_messages,
    ros_version,
    write_bag,
    write_messages,
)

__all__ = [
    "ADAPTERS",
    "BagSource",
    "BagReport",
    "BagInfo",
    "TopicSummary",
    "open_bag",
    "bag_info",
    "bag_format",
    "format_topics",
    "FORMATS",
    "BagMessage",
    "write_bag",
    "write_messages",
    "ros_messages",
    "ros_version",
    "WRITE_FORMATS",
]
