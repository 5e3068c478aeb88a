"""Property tests of the bag reader (roughsense.io.bags: open_bag / records, bag_info; issue 14
items 5 and 7). A small run written with the project's own writers in every format the toolkit
reads — ROS 1 .bag, ROS 2 sqlite3 and mcap folders, a ROS 1-profile .mcap — is bit-flipped, cut,
spliced and overwritten: each damaged bag either reads with the damage reported (or reads what
the intact bag holds), or raises a RoughSenseError on one line naming the bag; never another
exception, never a hang (each example is bounded by an alarm)."""

from __future__ import annotations

import contextlib
import math
import shutil
import signal
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from roughsense.core.records import CloudMap, ImuSample, Pose, Speed
from roughsense.errors import RoughSenseError
from roughsense.io.bags import bag_info, open_bag, ros_messages, write_messages
from roughsense.io.bags.mcap_ros1 import write_ros1_mcap
from tests.property._settings import bounded
from tests.property.test_cloud_readers import mutated

T0 = 1000.0
FORMATS = {"ros1": "run.bag", "ros2": "run_sqlite", "ros2-mcap": "run_mcap", "ros1-mcap": "run_ros1.mcap"}
HANG_S = 30


def small_run() -> list:
    """0.5 s: IMU at 200 Hz, poses at 20 Hz, speeds at 10 Hz, one cloud of 60 points."""
    rng = np.random.default_rng(3)
    recs: list = [
        ImuSample(T0 + i / 200, *map(float, rng.normal(0, 0.5, 3) + [0, 0, 9.81])) for i in range(100)
    ]
    for i in range(10):
        phi = 0.3 * i
        recs.append(Pose(T0 + i / 20, math.cos(phi), math.sin(phi), 0.0, 0.0, 0.0, 0.0, 1.0))
    recs += [Speed(T0 + 0.003 + i / 10, 0.5) for i in range(5)]
    recs.append(CloudMap(T0 + 0.2, rng.uniform(-3, 3, (60, 3)).astype(np.float32).astype(np.float64)))
    recs.sort(key=lambda r: r.t)
    return recs


def _data_file(p: Path) -> Path:
    return p if p.is_file() else next(x for x in p.iterdir() if x.suffix in (".db3", ".mcap"))


@pytest.fixture(scope="module")
def intact(tmp_path_factory):
    """{format: (bag path, records read from the intact bag)}."""
    d = tmp_path_factory.mktemp("bags")
    out = {}
    for fmt, name in FORMATS.items():
        if fmt == "ros1-mcap":
            p = write_ros1_mcap(d / name, ros_messages(small_run(), fmt="ros1"))
        else:
            p = write_messages(d / name, ros_messages(small_run(), fmt=fmt), fmt)
        with open_bag(p) as bag:
            out[fmt] = (p, len(list(bag.records())))
            assert bag.report.ok, bag.report.warnings()
    return out


@contextlib.contextmanager
def bounded_time(seconds: int):
    def hang(signum, frame):
        raise AssertionError(f"the bag reader hung (more than {seconds} s on one small bag)")

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def damaged_copy(tmp: Path, src: Path, data, meta: bool) -> Path:
    dst = tmp / src.name
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copy(src, dst)
    f = dst / "metadata.yaml" if meta else _data_file(dst)
    raw = f.read_bytes()
    f.write_bytes(data.draw(mutated(raw, len(raw) // 8), label=f"damaged {f.name}"))
    return dst


def read_or_refuse(p: Path, intact_n: int) -> None:
    try:
        with bounded_time(HANG_S), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with open_bag(p) as bag:
                n = len(list(bag.records(batch_imu=True)))
                rep = bag.report
    except RoughSenseError as e:
        # one line (a wrong topic type: one line, then the bag's topic table)
        msg = str(e)
        assert str(p) in msg and "\n" not in msg, msg
        event(f"refused: {type(e).__name__}")
        return
    damage = rep.truncated or rep.corrupt or rep.warnings()
    event("read, damage reported" if damage else "read, nothing reported")
    # undamaged records only (the damage hit nothing that was read) or the damage in the report;
    # batch_imu: the 100 IMU samples come in batches, so compare against the intact count loosely
    assert damage or n == intact_n, (n, intact_n)
    if not damage:
        assert rep.incomplete(n) == "" or n == 0


@bounded(40)
@given(fmt=st.sampled_from(sorted(FORMATS)), data=st.data())
def test_damaged_bags_read_with_the_damage_reported_or_are_refused(tmp_path_factory, intact, fmt, data):
    src, _ = intact[fmt]
    with open_bag(src) as bag:
        intact_n = len(list(bag.records(batch_imu=True)))
    meta = src.is_dir() and data.draw(st.integers(0, 5), label="metadata") == 0
    p = damaged_copy(tmp_path_factory.mktemp("dmg"), src, data, meta)
    read_or_refuse(p, intact_n)


@bounded(25)
@given(fmt=st.sampled_from(sorted(FORMATS)), data=st.data())
def test_bag_info_of_damaged_bags(tmp_path_factory, intact, fmt, data):
    src, _ = intact[fmt]
    p = damaged_copy(tmp_path_factory.mktemp("info"), src, data, False)
    try:
        with bounded_time(HANG_S), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            info = bag_info(p)
            text = info.to_text()
    except RoughSenseError as e:
        assert str(p) in str(e) and "\n" not in str(e), str(e)
        event(f"refused: {str(e).replace(str(p), 'BAG')[:60]}")
        return
    assert isinstance(text, str) and text
