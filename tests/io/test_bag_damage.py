"""Damaged bags (issue 14 item 5): a bag that rosbags stops reading midway is a partial run (the
time span read and the messages skipped per topic in :meth:`BagReport.incomplete`), a bag that
cannot be read at all is a one-line BagError, and a run with no update says why. Small bags of every format, written
with the project's bag writer and then cut or overwritten."""

from __future__ import annotations

from pathlib import Path

import pytest

from roughsense.errors import BagError
from roughsense.io.bags import BagMessage, open_bag, ros_messages, write_bag, write_messages
from tests.io.test_bag_io import DRIFT, FORMATS, T0, synthetic_run


def _data_file(p: Path) -> Path:
    return p if p.is_file() else next(x for x in p.iterdir() if x.suffix in (".db3", ".mcap"))


def _damaged(tmp_path: Path, fmt: str, frac: float, how: str) -> Path:
    p = write_bag(tmp_path / FORMATS[fmt], synthetic_run(), fmt=fmt)
    f = _data_file(p)
    data = bytearray(f.read_bytes())
    m = int(len(data) * frac)
    if how == "cut":
        data = data[:m]
    else:
        data[m : m + 200] = b"\xff" * 200
    f.write_bytes(bytes(data))
    return p


def test_bag_stopped_midway_gives_the_partial_reason(tmp_path):
    p = _damaged(tmp_path, "ros1", 0.5, "flip")
    with open_bag(p) as bag:
        list(bag.records(batch_imu=True))
        why = bag.report.incomplete(3)
    assert "could not be read to the end" in why and "bag time 1000.000-" in why
    assert "messages skipped per topic:" in why and "/livox/imu: " in why and "\n" not in why


def test_report_span_and_skipped(tmp_path):
    p = _damaged(tmp_path, "ros1", 0.3, "flip")
    with open_bag(p) as bag:
        n = len(list(bag.records()))
        rep = bag.report
    assert rep.truncated and 0 < n < 232
    sk = rep.skipped()
    assert sk["/livox/imu"] > 0 and sum(rep.read.values()) + sum(sk.values()) == sum(rep.expected.values())
    assert rep.span[0] == pytest.approx(T0, abs=0.01) and rep.span[0] <= rep.span[1] < T0 + 1
    assert "messages skipped per topic" in rep.warnings()[-1]
    assert rep.incomplete(5).startswith(f"bag {p} could not be read to the end")


def test_intact_bag_is_complete(tmp_path):
    p = write_bag(tmp_path / "run.bag", synthetic_run(), fmt="ros1")
    with open_bag(p) as bag:
        list(bag.records())
        rep = bag.report
    assert not rep.truncated and rep.skipped() == {} and rep.incomplete(3) == ""


@pytest.mark.parametrize("fmt", list(FORMATS))
@pytest.mark.parametrize("how", ["cut", "flip"])
@pytest.mark.parametrize("frac", [0.3, 0.6, 0.9])
def test_damaged_bags_never_give_a_complete_unreported_run(tmp_path, fmt, how, frac):
    """Every damaged bag either fails with a one-line BagError naming it, or reads with the damage
    reported, or reads as many records as the intact bag (the damage hit nothing that was read)."""
    p = _damaged(tmp_path, fmt, frac, how)
    try:
        with open_bag(p) as bag:
            n = len(list(bag.records()))
            rep = bag.report
    except BagError as e:
        assert str(p) in str(e) and "\n" not in str(e)
        return
    assert n == 232 or rep.truncated or rep.corrupt or rep.warnings()


def test_no_update_says_why(tmp_path):
    msgs = [m for m in ros_messages(synthetic_run(), fmt="ros1", odom_drift=DRIFT) if m.topic != "/cloud_map"]
    bad = [
        BagMessage("/cloud_map", "sensor_msgs/msg/PointCloud2", int((T0 + t) * 1e9), bytes(range(7)))
        for t in (0.3, 0.8)
    ]
    p = write_messages(tmp_path / "run.bag", sorted(msgs + bad, key=lambda m: m.t_ns), "ros1")
    with open_bag(p) as bag:
        list(bag.records(batch_imu=True))
        rep = bag.report
    assert rep.incomplete(None) == "" and rep.incomplete(4) == ""
    why = rep.incomplete(0)
    assert why.startswith("no update at all: no cloud record could be read")
    assert "2 message(s) on /cloud_map could not be decoded" in why


def test_unreadable_during_topic_choice_is_a_bag_error(tmp_path):
    p = _damaged(tmp_path, "ros2-mcap", 0.5, "flip")
    try:
        with open_bag(p) as bag:
            list(bag.records())
    except BagError as e:
        assert f"cannot read bag {p}" in str(e)


def test_far_point_in_a_bag_cloud_is_dropped_and_reported(tmp_path):
    import numpy as np

    from roughsense.app.pipeline import run_bag
    from roughsense.config import BagConfig, Config
    from roughsense.core.records import CloudMap

    recs = synthetic_run()
    k = next(i for i, r in enumerate(recs) if isinstance(r, CloudMap))
    pts = recs[k].points.copy()
    pts[3] = (2.0**60, 1.0, 0.0)  # a bit-flipped exponent
    recs[k] = CloudMap(recs[k].t, pts)
    p = write_bag(tmp_path / "run.bag", recs, fmt="ros1")
    with open_bag(p) as bag:
        clouds = [r for r in bag.records() if isinstance(r, CloudMap)]
        rep = bag.report
    assert rep.far_points == 1 and len(clouds[0]) == len(pts) - 1
    assert any("bag.max_extent" in w and "1.15292e+18" in w for w in rep.warnings())
    res = run_bag(p)  # the run goes on: the grid does not follow the far point
    assert not res.partial and len(res.estimator.updates) > 0
    with open_bag(p, BagConfig(max_extent=0.0)) as bag:
        clouds = [r for r in bag.records() if isinstance(r, CloudMap)]
    assert len(clouds[0]) == len(pts) and bag.report.far_points == 0
    assert Config().bag.max_extent == 1000.0 and np.isfinite(pts).all()


def test_run_of_a_bag_stopped_midway_is_partial_exit_2(tmp_path, capsys):
    import json

    from roughsense.cli import main

    p = _damaged(tmp_path, "ros1", 0.5, "flip")
    code = main(["run", str(p), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "could not be read to the end" in err
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["partial"] is True and "messages skipped per topic: " in s["reason"]
    assert "bag time 1000.000-" in s["reason"]


def test_run_with_no_update_says_why_exit_2(tmp_path, capsys):
    from roughsense.cli import main

    msgs = [m for m in ros_messages(synthetic_run(), fmt="ros1", odom_drift=DRIFT) if m.topic != "/cloud_map"]
    bad = [
        BagMessage("/cloud_map", "sensor_msgs/msg/PointCloud2", int((T0 + t) * 1e9), bytes(range(7)))
        for t in (0.3, 0.8)
    ]
    p = write_messages(tmp_path / "run.bag", sorted(msgs + bad, key=lambda m: m.t_ns), "ros1")
    code = main(["run", str(p), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "no update at all: no cloud record could be read" in err and "could not be decoded" in err


def test_reader_ending_quietly_short_of_the_index_is_truncated(tmp_path):
    """200 zero bytes in an mcap chunk: rosbags' mcap reader ends there without an error (found by
    fuzz/redteam.py: a run of 9 of 12 updates, exit 0, "partial": false, no problem reported)."""
    p = write_bag(tmp_path / "run_mcap", synthetic_run(), fmt="ros2-mcap")
    f = _data_file(p)
    data = bytearray(f.read_bytes())
    m = int(len(data) * 0.3)
    data[m : m + 200] = b"\0" * 200
    f.write_bytes(bytes(data))
    with open_bag(p) as bag:
        n = len(list(bag.records()))
        rep = bag.report
    assert 0 < n < 232 and rep.skipped()
    assert rep.truncated.startswith(f"the reader ended {sum(rep.skipped().values())} message(s) short")
    assert rep.incomplete(3).startswith(f"bag {p} could not be read to the end")
