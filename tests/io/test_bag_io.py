"""Bags: real ROS 1 / ROS 2 sqlite3 / ROS 2 mcap files written with rosbags' writers in tmp_path,
read back with roughsense.io.bags (AnyReader)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from roughsense.cli import main as cli_main
from roughsense.config import BagConfig
from roughsense.core.records import CloudMap, ImuBatch, ImuSample, Pose, Speed
from roughsense.errors import BagError, InputFileError
from roughsense.io.bags import (
    BagMessage,
    bag_format,
    bag_info,
    open_bag,
    ros_messages,
    write_bag,
    write_messages,
)
from roughsense.io.ros.messages import make_header, time_msg, typestore
from roughsense.io.ros.pointcloud2 import encode_pointcloud2
from roughsense.io.ros.tf_tree import compose, inverse, yaw_quaternion

FORMATS = {"ros2": "run_sqlite", "ros2-mcap": "run_mcap", "ros1": "run.bag"}
T0 = 1000.0
DRIFT = (0.4, -0.3, 0.05) + yaw_quaternion(0.2)  # map -> odom, non-identity


def synthetic_run() -> list:
    """1 s: IMU at 200 Hz, poses on a circle of radius 2 m at 20 Hz, cmd_vel at 10 Hz, two clouds."""
    rng = np.random.default_rng(11)
    recs: list = []
    for i in range(200):
        a = rng.normal(0, 0.5, 3) + [0, 0, 9.81]
        recs.append(ImuSample(T0 + i / 200, *map(float, a)))
    for i in range(20):
        phi = 2 * math.pi * i / 20
        recs.append(
            Pose(
                T0 + i / 20,
                2 * math.cos(phi),
                2 * math.sin(phi),
                0.01 * i,
                *yaw_quaternion(phi + math.pi / 2),
            )
        )
    for i in range(10):
        recs.append(Speed(T0 + 0.003 + i / 10, 0.6 + 0.01 * i))
    for k, t in enumerate((0.3, 0.8)):
        pts = rng.uniform(-5, 5, (150 + 50 * k, 3)).astype(np.float32).astype(np.float64)  # float32-exact
        recs.append(CloudMap(T0 + t, pts))
    return recs


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("bags")
    recs = synthetic_run()
    paths = {
        fmt: write_bag(d / name, recs, BagConfig(), fmt=fmt, odom_drift=DRIFT)
        for fmt, name in FORMATS.items()
    }
    return recs, paths


def _read(path, cfg=None, **kw):
    with open_bag(path, cfg or BagConfig()) as bag:
        out = list(bag.records(**kw))
        return out, bag.report


def _split(recs):
    return {cls: [r for r in recs if isinstance(r, cls)] for cls in (ImuSample, Pose, Speed, CloudMap)}


def _pose_close(a: Pose, b: Pose, tol=1e-9) -> bool:
    qa, qb = np.array([a.qx, a.qy, a.qz, a.qw]), np.array([b.qx, b.qy, b.qz, b.qw])
    return (
        abs(a.t - b.t) < 1e-6
        and np.allclose([a.x, a.y, a.z], [b.x, b.y, b.z], atol=tol)
        and min(np.abs(qa - qb).max(), np.abs(qa + qb).max()) < tol
    )


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_roundtrip_equals_what_was_written(bags, fmt):
    recs, paths = bags
    assert bag_format(paths[fmt])[1] == {"ros2": "ros2-sqlite3"}.get(fmt, fmt)
    out, rep = _read(paths[fmt])
    assert rep.ok, rep.warnings()
    assert rep.notes() == ["/cmd_vel: messages have no header; bag (receive) time used"]
    ts = [r.t for r in out]
    assert ts == sorted(ts)
    got, want = _split(out), _split(recs)
    assert len(got[ImuSample]) == 200
    for g, w in zip(got[ImuSample], want[ImuSample]):
        assert abs(g.t - w.t) < 1e-6 and (g.ax, g.ay, g.az) == (w.ax, w.ay, w.az)
    # poses: written as map->odom (drift) + odom->base, read back composed through the chain
    assert len(got[Pose]) == 20
    assert all(_pose_close(g, w) for g, w in zip(got[Pose], want[Pose]))
    assert [s.v for s in got[Speed]] == [s.v for s in want[Speed]]
    assert [round(s.t, 6) for s in got[Speed]] == [round(s.t, 6) for s in want[Speed]]
    assert len(got[CloudMap]) == 2
    for g, w in zip(got[CloudMap], want[CloudMap]):
        np.testing.assert_array_equal(g.points, w.points)
        assert g.frame == "map" and g.points.dtype == np.float64
    assert rep.counts == {"ImuSample": 200, "Pose": 20, "Speed": 10, "CloudMap": 2}


def test_three_formats_give_identical_records(bags):
    _, paths = bags
    reads = [_read(p)[0] for p in paths.values()]
    for other in reads[1:]:
        assert len(other) == len(reads[0])
        for a, b in zip(reads[0], other):
            assert type(a) is type(b)
            if isinstance(a, CloudMap):
                assert a.t == b.t
                np.testing.assert_array_equal(a.points, b.points)
            else:
                assert a == b


def test_bag_metadata_and_batches(bags):
    _, paths = bags
    info = bag_info(paths["ros2-mcap"])
    assert info.format == "ros2-mcap" and info.message_count == 200 + 20 + 20 + 10 + 2
    assert info.start == pytest.approx(T0) and info.duration == pytest.approx(0.995, abs=1e-6)
    tab = info.table()
    assert dict(zip(tab.topic, tab["count"])) == {
        "/livox/imu": 200,
        "/tf": 20,
        "/odom": 20,
        "/cmd_vel": 10,
        "/cloud_map": 2,
    }
    assert dict(zip(tab.topic, tab.type))["/tf"] == "tf2_msgs/msg/TFMessage"
    with open_bag(paths["ros1"]) as bag:
        assert bag.topics["/livox/imu"].count == 200
        assert bag.time_range[0] == pytest.approx(T0)
        batched = list(bag.records(batch_imu=True, max_batch=64))
        assert bag.position == pytest.approx(T0 + 0.995)
    batches = [r for r in batched if isinstance(r, ImuBatch)]
    assert sum(len(b) for b in batches) == 200 and max(len(b) for b in batches) <= 64
    singles = _split(_read(paths["ros1"])[0])[ImuSample]
    np.testing.assert_array_equal(
        np.concatenate([b.acc for b in batches]), [[s.ax, s.ay, s.az] for s in singles]
    )


def test_info_cli_prints_topics(bags, capsys):
    _, paths = bags
    assert cli_main(["info", str(paths["ros2"]), "--check"]) == 0
    out = capsys.readouterr().out
    assert "ros2-sqlite3" in out and "/livox/imu" in out and "sensor_msgs/msg/Imu" in out and "200" in out
    assert "no problems found" in out
    assert cli_main(["info", str(paths["ros2"].parent / "nope.bag")]) == 2
    assert "nope.bag does not exist" in capsys.readouterr().err


@pytest.mark.parametrize("fmt", ["ros2", "ros1"])
def test_pose_and_speed_from_odometry(bags, fmt):
    recs, paths = bags
    cfg = BagConfig(pose_source="odom", speed_source="odom")
    out, rep = _read(paths[fmt], cfg)
    assert rep.ok, rep.warnings()
    got, want = _split(out), _split(recs)
    # odometry pose is odom->base; map->odom comes from /tf
    assert len(got[Pose]) == 20 and all(_pose_close(g, w) for g, w in zip(got[Pose], want[Pose]))
    # odometry twist = latest cmd_vel speed at the pose time (0 before the first one)
    speeds = [0.0] + [
        0.6 + 0.01 * ((i - 1) // 2) for i in range(1, 20)
    ]  # pose i at i/20 s, speed j at j/10 + 0.003 s
    np.testing.assert_allclose([s.v for s in got[Speed]], speeds)


def test_tf_chain_hand_computed(tmp_path):
    """map->odom: t = (1, 2, 0), yaw 90 deg (on /tf_static); odom->base: t = (3, 0, 0), yaw 90 deg.
    map->base = (1, 2, 0) + Rz(90)(3, 0, 0) = (1, 5, 0), yaw 180 deg -> q = (0, 0, 1, 0).
    A cloud point (1, 0, 0) in frame 'odom' is (1, 2, 0) + Rz(90)(1, 0, 0) = (1, 3, 0) in 'map'."""
    ts = typestore(2)
    T = ts.types

    def tfmsg(t_ns, parent, child, xyz, yaw):
        q = yaw_quaternion(yaw)
        tr = T["geometry_msgs/msg/TransformStamped"](
            header=make_header(ts, t_ns, parent),
            child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        )
        return T["tf2_msgs/msg/TFMessage"](transforms=[tr])

    base = [ImuSample(T0 + i / 200, 0.0, 0.0, 9.81) for i in range(20)] + [Speed(T0, 0.5)]
    msgs = ros_messages(base)
    s = 1_000_000_000
    t0 = int(T0 * s)
    msgs += [
        BagMessage(
            "/tf_static", "tf2_msgs/msg/TFMessage", t0, tfmsg(t0, "map", "odom", (1.0, 2.0, 0.0), math.pi / 2)
        ),
        BagMessage(
            "/tf",
            "tf2_msgs/msg/TFMessage",
            t0 + s // 100,
            tfmsg(t0 + s // 100, "odom", "base_footprint", (3.0, 0.0, 0.0), math.pi / 2),
        ),
        BagMessage(
            "/tf",
            "tf2_msgs/msg/TFMessage",
            t0 + s // 20,
            tfmsg(t0 + s // 20, "/odom", "base_footprint", (3.0, 1.0, 0.0), 0.0),
        ),
        BagMessage(
            "/cloud_map",
            "sensor_msgs/msg/PointCloud2",
            t0 + s // 50,
            encode_pointcloud2(ts, np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 2.0]]), t0 + s // 50, "odom"),
        ),
    ]
    path = write_messages(tmp_path / "chain", sorted(msgs, key=lambda m: m.t_ns))
    out, rep = _read(path)
    assert rep.ok, rep.warnings()
    poses = _split(out)[Pose]
    assert len(poses) == 2  # one per update of the lowest dynamic edge; the static edge emits none
    p = poses[0]
    assert p.t == pytest.approx(T0 + 0.01)
    np.testing.assert_allclose(
        [p.x, p.y, p.z, p.qx, p.qy, p.qz, abs(p.qw)], [1, 5, 0, 0, 0, 1, 0], atol=1e-12
    )
    assert p.yaw == pytest.approx(math.pi, abs=1e-12) or p.yaw == pytest.approx(-math.pi, abs=1e-12)
    # second: odom->base = (3, 1, 0), yaw 0 -> map: (1, 2) + Rz(90)(3, 1) = (1 - 1, 2 + 3) = (0, 5), yaw 90
    q = poses[1]
    np.testing.assert_allclose([q.x, q.y, q.yaw], [0.0, 5.0, math.pi / 2], atol=1e-12)
    cloud = _split(out)[CloudMap][0]
    np.testing.assert_allclose(cloud.points, [[1.0, 3.0, 0.0], [1.0, 2.0, 2.0]], atol=1e-12)
    assert cloud.frame == "map" and cloud.meta["source_frame"] == "odom"
    # the same with our compose/inverse (independent of the reader's chain walk)
    T_mo = (1.0, 2.0, 0.0) + yaw_quaternion(math.pi / 2)
    T_ob = (3.0, 0.0, 0.0) + yaw_quaternion(math.pi / 2)
    np.testing.assert_allclose(compose(T_mo, T_ob)[:3], [1, 5, 0], atol=1e-12)
    np.testing.assert_allclose(compose(inverse(T_mo), compose(T_mo, T_ob)), T_ob, atol=1e-12)


def test_missing_topic_lists_the_bag_topics(bags):
    _, paths = bags
    # with auto_topics (default) the only Imu topic is used instead, and the report says so
    with open_bag(paths["ros2"], BagConfig(imu_topic="/imu/data")) as bag:
        assert bag.cfg.imu_topic == "/livox/imu"
        assert bag.plan.notes == [
            "bag.imu_topic: /imu/data is not in the bag; using /livox/imu (sensor_msgs/msg/Imu, 200 messages)"
        ]
    with pytest.raises(BagError) as e:
        open_bag(paths["ros2"], BagConfig(imu_topic="/imu/data", auto_topics=False))
    msg = str(e.value)
    assert "\n" not in msg  # one line: the topic, the type expected, the candidates of that type
    assert "missing topic /imu/data for the IMU (bag.imu_topic), expected type sensor_msgs/msg/Imu" in msg
    assert "(the bag's topics of that type: /livox/imu (sensor_msgs/msg/Imu, 200 messages))" in msg
    with pytest.raises(BagError) as e:
        open_bag(paths["ros1"], BagConfig(cloud_topic="/livox/imu"))
    msg = str(e.value)
    assert "\n" not in msg and str(paths["ros1"]) in msg
    assert (
        "topic /livox/imu (cloud (map or scans), bag.cloud_topic) has type sensor_msgs/msg/Imu, "
        "expected sensor_msgs/msg/PointCloud2 (the bag's topics of that type: /cloud_map "
        "(sensor_msgs/msg/PointCloud2, 2 messages))"
    ) in msg


def test_bad_paths(tmp_path):
    with pytest.raises(InputFileError, match="nothere.bag does not exist"):
        open_bag(tmp_path / "nothere.bag")
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"this is not a bag" * 10)
    with pytest.raises(BagError, match="junk.bag"):
        open_bag(junk)
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(InputFileError, match="no metadata.yaml"):
        open_bag(tmp_path / "empty_dir")
    (tmp_path / "x.txt").write_text("hi")
    with pytest.raises(InputFileError, match="expected a ROS 1 .bag"):
        bag_info(tmp_path / "x.txt")


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_corrupt_messages_are_skipped_and_reported(tmp_path, fmt):
    recs = synthetic_run()
    msgs = ros_messages(recs, fmt=fmt, odom_drift=DRIFT)
    garbage = BagMessage(
        "/livox/imu", "sensor_msgs/msg/Imu", int((T0 + 0.5012) * 1e9), b"\x00\x01\x00\x00garbage!"
    )
    bad_cloud = BagMessage(
        "/cloud_map", "sensor_msgs/msg/PointCloud2", int((T0 + 0.6) * 1e9), bytes(range(7))
    )
    path = write_messages(
        tmp_path / FORMATS[fmt], sorted(msgs + [garbage, bad_cloud], key=lambda m: m.t_ns), fmt
    )
    out, rep = _read(path)
    assert rep.corrupt == {"/livox/imu": 1, "/cloud_map": 1}
    assert any("could not be decoded" in w and "/livox/imu" in w for w in rep.warnings())
    got = _split(out)
    assert len(got[ImuSample]) == 200 and len(got[CloudMap]) == 2 and len(got[Pose]) == 20


def test_out_of_order_stamps_time_jump_and_pose_gap(tmp_path):
    recs = synthetic_run()
    msgs = ros_messages(recs)
    ts = typestore(2)
    imu = [m for m in msgs if m.topic == "/livox/imu"]
    # swap the header stamps of IMU messages 50 and 51 (bag times stay in order)
    a, b = imu[50].msg.header, imu[51].msg.header
    a.stamp, b.stamp = b.stamp, a.stamp
    # everything from 0.6 s on happens 5 s later (stamps and bag times): a time jump for IMU and poses
    shifted = []
    for m in msgs:
        if m.t_ns >= int((T0 + 0.6) * 1e9):
            dt = 5_000_000_000
            inner = getattr(m.msg, "header", None)
            if inner is not None:
                inner.stamp = time_msg(ts, m.t_ns + dt)
            for tr in getattr(m.msg, "transforms", []):
                tr.header.stamp = time_msg(ts, m.t_ns + dt)
            m = dataclasses.replace(m, t_ns=m.t_ns + dt)
        shifted.append(m)
    # and no TF at all between 0.2 s and 0.5 s: a pose gap of 0.3 s > max_pose_gap 0.25 s
    shifted = [
        m
        for m in shifted
        if not (m.topic == "/tf" and int((T0 + 0.2) * 1e9) < m.t_ns < int((T0 + 0.5) * 1e9))
    ]
    path = write_messages(tmp_path / "odd", shifted)
    out, rep = _read(path, BagConfig(max_pose_gap=0.25))
    assert rep.out_of_order == {"/livox/imu": 1}
    ts_out = [r.t for r in out]
    assert ts_out == sorted(ts_out)  # re-sorted across topics and within the IMU stream
    assert len(_split(out)[ImuSample]) == 200
    jumps = {(topic, round(t0, 3), round(t1, 3)) for topic, t0, t1 in rep.time_jumps}
    assert ("/livox/imu", T0 + 0.595, T0 + 5.6) in jumps
    assert ("/tf", T0 + 0.55, T0 + 5.6) in jumps
    gaps = [(round(t0, 3), round(t1, 3)) for t0, t1 in rep.pose_gaps]
    assert (T0 + 0.2, T0 + 0.5) in gaps and (T0 + 0.55, T0 + 5.6) in gaps
    text = "\n".join(rep.warnings())
    assert (
        "time jump of 5.005 s" in text
        and "no pose for 0.300 s" in text
        and "earlier than the previous" in text
    )


def test_late_records_zero_stamps_and_unresolved_cloud_frame(tmp_path):
    recs = [r for r in synthetic_run() if not isinstance(r, CloudMap)]
    msgs = ros_messages(recs)
    ts = typestore(2)
    s = 1_000_000_000
    # a cloud stamped 2 s before it was received (late beyond the 0.5 s window): re-stamped, kept
    late_cloud = encode_pointcloud2(ts, np.ones((5, 3)), int((T0 - 1.2) * s), "map")
    msgs.append(BagMessage("/cloud_map", "sensor_msgs/msg/PointCloud2", int((T0 + 0.8) * s), late_cloud))
    # an IMU message (at 0.75 s) stamped 1 s in the past: dropped; one with a zero stamp: bag time used
    imu = [m for m in msgs if m.topic == "/livox/imu"]
    imu[150].msg.header.stamp = time_msg(ts, imu[150].t_ns - s)
    imu[120].msg.header.stamp = time_msg(ts, 0)
    path = write_messages(tmp_path / "late", sorted(msgs, key=lambda m: m.t_ns))
    out, rep = _read(path)
    assert (
        rep.late_dropped == {"/livox/imu": 1}
        and rep.late_clouds == 1
        and rep.zero_stamps == {"/livox/imu": 1}
    )
    clouds = _split(out)[CloudMap]
    assert len(clouds) == 1 and clouds[0].meta["late_stamp"] == pytest.approx(T0 - 1.2)
    assert [r.t for r in out] == sorted(r.t for r in out)
    assert len(_split(out)[ImuSample]) == 199
    # a cloud in a frame that TF never connects to the map: error naming both frames
    msgs2 = ros_messages(recs) + [
        BagMessage(
            "/cloud_map",
            "sensor_msgs/msg/PointCloud2",
            int((T0 + 0.5) * s),
            encode_pointcloud2(ts, np.ones((5, 3)), int((T0 + 0.5) * s), "velodyne"),
        )
    ]
    path2 = write_messages(tmp_path / "noframe", sorted(msgs2, key=lambda m: m.t_ns))
    with pytest.raises(BagError, match=r"frame 'velodyne'.*from 'map'"):
        _read(path2)


def test_write_bag_refuses_to_overwrite(tmp_path):
    recs = synthetic_run()[:5]
    p = write_bag(tmp_path / "a.bag", recs, fmt="ros1")
    with pytest.raises(BagError, match="exists already"):
        write_bag(p, recs, fmt="ros1")
    write_bag(p, recs[:3], fmt="ros1", overwrite=True)
    assert bag_info(p).message_count == 3
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.bag"]  # no temporary left behind
    with pytest.raises(BagError, match="bag format 'ros3'"):
        write_bag(tmp_path / "b", recs, fmt="ros3")


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_truncated_bag_raises_naming_the_path(tmp_path, fmt):
    p = write_bag(tmp_path / FORMATS[fmt], synthetic_run(), fmt=fmt)
    f = p if p.is_file() else next(x for x in p.iterdir() if x.suffix in (".db3", ".mcap"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    with pytest.raises(BagError, match=f"cannot read bag {p}"):
        open_bag(p)


def test_damaged_chunk_keeps_what_was_read(tmp_path):
    p = write_bag(tmp_path / "run.bag", synthetic_run(), fmt="ros1")
    data = bytearray(p.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 200] = b"\xff" * 200
    p.write_bytes(bytes(data))
    out, rep = _read(p)
    assert rep.truncated and "reading stopped early" in rep.warnings()[-1]
    assert 0 < len(out) < 252
    assert [r.t for r in out] == sorted(r.t for r in out)


def test_adapters_table_gives_the_accepted_types():
    from roughsense.io.bags import ADAPTERS
    from roughsense.io.bags.adapters import msgtypes

    assert {t: a.role for t, a in ADAPTERS.items()} == {
        "sensor_msgs/msg/Imu": "imu",
        "sensor_msgs/msg/PointCloud2": "cloud",
        "tf2_msgs/msg/TFMessage": "tf",
        "tf/msg/tfMessage": "tf",
        "nav_msgs/msg/Odometry": "odom",
        "geometry_msgs/msg/Twist": "twist",
        "geometry_msgs/msg/TwistStamped": "twist",
        "sensor_msgs/msg/JointState": "joints",
    }
    assert msgtypes("twist") == ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")
    assert msgtypes("gps") == ()
