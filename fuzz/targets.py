"""Fuzz targets of the readers (issue 14 item 7): each takes the fuzzer's bytes as one input file
(or message), calls the reader, and fails — an uncaught exception, which the fuzzer records as a
crash — when the reader raises anything but its one-line error naming the input, or returns
something a damaged input must not give (phantom points, non-finite values, a point count other
than the header's).

``python fuzz/targets.py TARGET [libFuzzer options] [CORPUS ...]`` runs one under atheris
(``fuzz/run.py`` runs several with a time budget; ``make fuzz``). :data:`SEEDS` makes each
target's starting corpus with the project's own writers.
"""

from __future__ import annotations

import os
import sys
import tempfile
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: where inputs are written to be read back (a RAM disk when there is one)
WORK = Path(
    tempfile.mkdtemp(prefix="roughsense-fuzz-", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
)


def _one_line(e: BaseException, path) -> None:
    msg = str(e)
    if "\n" in msg or (path is not None and str(path) not in msg):
        raise AssertionError(f"not a one-line error naming {path}: {msg!r}")


# ------------------------------------------------------------------------------------- clouds
def _declared(data: bytes, suffix: str) -> int | None:
    from tests.property.test_cloud_readers import declared

    return declared(data, suffix)


def cloud(suffix: str):
    def target(data: bytes) -> None:
        import numpy as np

        from roughsense.errors import InputFileError, PointCloudError
        from roughsense.io.clouds import read_cloud

        p = WORK / f"in.{suffix}"
        p.write_bytes(data)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cf = read_cloud(p)
        except (InputFileError, PointCloudError) as e:
            _one_line(e, p)
            return
        pts = cf.points
        assert pts.ndim == 2 and pts.shape[1] == 3 and pts.shape[0] >= 1 and np.isfinite(pts).all()
        if suffix in ("ply", "pcd"):
            n = _declared(data, suffix)
            assert cf.n_read == n == pts.shape[0] + cf.n_dropped, (cf.n_read, n, pts.shape)

    return target


def las(suffix: str):
    def target(data: bytes) -> None:
        import numpy as np

        from roughsense.errors import InputFileError, PointCloudError
        from roughsense.io.chunked import chunked_cloud
        from roughsense.io.las import las_info, read_las

        p = WORK / f"in.{suffix}"
        p.write_bytes(data)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                n = las_info(p).n_points
                cf = read_las(p)
                cc = chunked_cloud(p)
                parts = [cc.read(a, b)[0] for a, b in cc.ranges(97)]
        except (InputFileError, PointCloudError) as e:
            _one_line(e, p)
            return
        assert cf.n_read == n and np.isfinite(cf.points).all()
        assert np.array_equal(np.concatenate(parts), cf.points)

    return target


def _seed_las(suffix: str) -> list[bytes]:
    import numpy as np

    from roughsense.io.las import write_las

    rng = np.random.default_rng(0)
    out = []
    for n, fmt in ((150, 6), (40, 1)):
        p = write_las(WORK / f"seed.{suffix}", np.round(rng.uniform(-50, 50, (n, 3)), 3), point_format=fmt)
        out.append(p.read_bytes())
    return out


# ----------------------------------------------------------------------------------- PointCloud2
def pointcloud2(data: bytes) -> None:
    """The bytes as a serialised ROS 2 (CDR) PointCloud2; what rosbags can deserialise is decoded."""
    import numpy as np

    from roughsense.errors import PointCloudError
    from roughsense.io.ros.messages import typestore
    from roughsense.io.ros.pointcloud2 import decode_pointcloud2

    ts = typestore(2)
    try:
        msg = ts.deserialize_cdr(data, "sensor_msgs/msg/PointCloud2")
    except Exception:  # noqa: BLE001 - not a message: rosbags' business (the replay counts it corrupt)
        return
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            got = decode_pointcloud2(msg, extra=("intensity", "t"), source="/cloud")
    except PointCloudError as e:
        _one_line(e, "/cloud")
        return
    assert np.isfinite(got.xyz).all() and got.xyz.shape[0] + got.n_dropped == got.n_total


# --------------------------------------------------------------------------------------- IMU CSV
def imu_csv(data: bytes) -> None:
    import numpy as np

    from roughsense.config import ImuConfig
    from roughsense.errors import ImuDataError, InputFileError
    from roughsense.io.imu_csv import read_imu_csv

    p = WORK / "imu.csv"
    p.write_bytes(data)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            log = read_imu_csv(p, imu_cfg=ImuConfig(sample_rate=100.0))
    except (ImuDataError, InputFileError) as e:
        _one_line(e, p)
        return
    assert np.isfinite(log.t).all() and np.isfinite(log.acc).all() and (np.diff(log.t) > 0).all()


# ---------------------------------------------------------------------------------------- config
def config(data: bytes) -> None:
    from roughsense.config import Config, load_config
    from roughsense.errors import ConfigError

    p = WORK / "config.yaml"
    p.write_bytes(data)
    try:
        cfg = load_config(p)
    except ConfigError as e:
        _one_line(e, p)
        if len(str(e)) > 2000:
            raise AssertionError(f"a {len(str(e))}-character error") from None
        return
    assert isinstance(cfg, Config)


# ------------------------------------------------------------------------------------------- bags
def bag(fmt: str):
    """``fmt``: ros1 (.bag), ros1-mcap (.mcap), ros2-mcap / ros2 (the data file of a ROS 2 bag
    folder whose metadata.yaml is intact; ``ros2-meta``: the metadata.yaml fuzzed instead)."""

    def target(data: bytes) -> None:
        from roughsense.errors import RoughSenseError
        from roughsense.io.bags import open_bag

        if fmt in ("ros1", "ros1-mcap"):
            p = WORK / ("in.bag" if fmt == "ros1" else "in.mcap")
            p.write_bytes(data)
        else:
            p = _ros2_folder(fmt, data)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                with open_bag(p) as b:
                    for _ in b.records(batch_imu=True):
                        pass
                    b.report.warnings()
                    b.report.incomplete(1)
        except RoughSenseError as e:
            _one_line(e, p)

    return target


_SEED_DIR = WORK / "seed-bags"


def _ros2_folder(fmt: str, data: bytes) -> Path:
    """A copy of the seed ROS 2 bag folder with its data file (or metadata.yaml) replaced by ``data``."""
    import shutil

    kind = "ros2-mcap" if fmt == "ros2-mcap" else "ros2"
    src = _seed_bag(kind)
    dst = WORK / f"in_{kind}"
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst)
    f = (
        dst / "metadata.yaml"
        if fmt == "ros2-meta"
        else next(x for x in dst.iterdir() if x.suffix in (".db3", ".mcap"))
    )
    f.write_bytes(data)
    return dst


def _seed_bag(fmt: str) -> Path:
    """The small seed bag of format ``fmt`` (written once per process)."""
    p = (
        _SEED_DIR
        / {"ros1": "run.bag", "ros2": "run_sqlite", "ros2-mcap": "run_mcap", "ros1-mcap": "run.mcap"}[fmt]
    )
    if p.exists():
        return p
    _SEED_DIR.mkdir(parents=True, exist_ok=True)
    from roughsense.io.bags import ros_messages, write_messages
    from roughsense.io.bags.mcap_ros1 import write_ros1_mcap
    from tests.property.test_bags import small_run

    if fmt == "ros1-mcap":
        return write_ros1_mcap(p, ros_messages(small_run(), fmt="ros1"), compression="none")
    return write_messages(p, ros_messages(small_run(), fmt=fmt), fmt)


# ------------------------------------------------------------------------------------------ seeds
def _seed_clouds(suffix: str) -> list[bytes]:
    import numpy as np
    import open3d as o3d

    rng = np.random.default_rng(0)
    pts = np.round(rng.uniform(1, 50, (12, 3)) * 8) / 8
    out = []
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    for ascii in (False, True):
        p = WORK / f"seed.{suffix}"
        o3d.io.write_point_cloud(str(p), pcd, write_ascii=ascii)
        out.append(p.read_bytes())
    if suffix == "pcd":
        o3d.io.write_point_cloud(str(p), pcd, compressed=True)
        out.append(p.read_bytes())
    return out


def _seed_npy() -> list[bytes]:
    import io

    import numpy as np

    out = []
    for arr in (np.random.default_rng(0).normal(0, 5, (8, 3)), np.arange(12, dtype=np.float32).reshape(4, 3)):
        buf = io.BytesIO()
        np.save(buf, arr)
        out.append(buf.getvalue())
    return out


def _seed_pointcloud2() -> list[bytes]:
    import numpy as np

    from roughsense.io.ros.messages import typestore
    from roughsense.io.ros.pointcloud2 import encode_pointcloud2

    ts = typestore(2)
    xyz = np.random.default_rng(0).normal(0, 5, (6, 3))
    out = []
    for kw in (
        {},
        {"xyz_dtype": "float64", "big_endian": True, "padding": 3},
        {"height": 2, "row_padding": 4},
    ):
        msg = encode_pointcloud2(ts, xyz, fields={"intensity": np.arange(6.0)}, **kw)
        out.append(bytes(ts.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2")))
    return out


def _seed_imu() -> list[bytes]:
    rows = "".join(f"{i / 100:.2f},0.1,-0.2,9.81\n" for i in range(20))
    ints = "".join(f"{i},1,-2,10\n" for i in range(20))
    return [("time,ax,ay,az\n" + rows).encode(), ("time,ax,ay,az\n" + ints).encode()]


def _seed_config() -> list[bytes]:
    from roughsense.config import describe

    return [describe().encode(), b"grid:\n  resolution: 0.25\n  window: 1.0e1\nbag:\n  imu_topic: /imu\n"]


def _seed_bag_bytes(fmt: str) -> list[bytes]:
    if fmt in ("ros1", "ros1-mcap"):
        return [_seed_bag(fmt).read_bytes()]
    folder = _seed_bag("ros2-mcap" if fmt == "ros2-mcap" else "ros2")
    if fmt == "ros2-meta":
        return [(folder / "metadata.yaml").read_bytes()]
    return [next(x for x in folder.iterdir() if x.suffix in (".db3", ".mcap")).read_bytes()]


TARGETS = {
    "cloud_ply": (cloud("ply"), lambda: _seed_clouds("ply")),
    "cloud_pcd": (cloud("pcd"), lambda: _seed_clouds("pcd")),
    "cloud_npy": (cloud("npy"), _seed_npy),
    "cloud_las": (las("las"), lambda: _seed_las("las")),
    "cloud_laz": (las("laz"), lambda: _seed_las("laz")),
    "pointcloud2": (pointcloud2, _seed_pointcloud2),
    "imu_csv": (imu_csv, _seed_imu),
    "config": (config, _seed_config),
    "bag_ros1": (bag("ros1"), lambda: _seed_bag_bytes("ros1")),
    "bag_ros1_mcap": (bag("ros1-mcap"), lambda: _seed_bag_bytes("ros1-mcap")),
    "bag_ros2_mcap": (bag("ros2-mcap"), lambda: _seed_bag_bytes("ros2-mcap")),
    "bag_ros2_sqlite": (bag("ros2"), lambda: _seed_bag_bytes("ros2")),
    "bag_ros2_metadata": (bag("ros2-meta"), lambda: _seed_bag_bytes("ros2-meta")),
}


def main(argv: list[str]) -> None:
    import atheris

    name = argv[1]
    target, _ = TARGETS[name]
    with atheris.instrument_imports(include=["roughsense"]):
        import roughsense.config
        import roughsense.io.bags
        import roughsense.io.chunked
        import roughsense.io.cloud_reader
        import roughsense.io.clouds
        import roughsense.io.imu_csv
        import roughsense.io.las
        import roughsense.io.ros.pointcloud2  # noqa: F401
    if name.startswith("bag_"):
        _seed_bag(
            "ros2-mcap"
            if name == "bag_ros2_mcap"
            else "ros2"
            if name.startswith("bag_ros2")
            else "ros1-mcap"
            if name == "bag_ros1_mcap"
            else "ros1"
        )
    atheris.Setup([argv[0], *argv[2:]], target)
    atheris.Fuzz()


if __name__ == "__main__":
    main(sys.argv)
