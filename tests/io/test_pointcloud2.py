"""PointCloud2 decoding from the message's own field table, and encoding (roughsense.io.ros.pointcloud2).

Messages are built byte by byte with ``struct`` (independent of the encoder), in the rosbags
message classes, and also round-tripped through real CDR / ROS 1 serialisation.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from roughsense.errors import PointCloudError
from roughsense.io.ros.messages import make_header, typestore
from roughsense.io.ros.pointcloud2 import decode_pointcloud2, encode_pointcloud2

TS = typestore(2)
PF = TS.types["sensor_msgs/msg/PointField"]
PC2 = TS.types["sensor_msgs/msg/PointCloud2"]

# code, struct char, size, sample values (representable exactly)
TYPES = {
    1: ("b", 1, [-7, 5, 127]),
    2: ("B", 1, [3, 200, 255]),
    3: ("h", 2, [-300, 12, 32767]),
    4: ("H", 2, [1, 40000, 65535]),
    5: ("i", 4, [-70000, 3, 2**31 - 1]),
    6: ("I", 4, [0, 3_000_000_000, 9]),
    7: ("f", 4, [1.5, -2.25, 1e-3]),
    8: ("d", 8, [math.pi, -1e10, 0.1]),
}


def _msg(
    fields, rows, point_step, big=False, height=1, row_pad=0, dense=True, frame="lidar", t_ns=5_000_000_123
):
    """fields: [(name, offset, code)]; rows: list of points, each a list of values in field order."""
    endian = ">" if big else "<"
    width = len(rows) // height
    data = bytearray()
    for r in range(height):
        for p in rows[r * width : (r + 1) * width]:
            pt = bytearray(b"\xee" * point_step)  # padding bytes are garbage on purpose
            for (_, off, code), val in zip(fields, p):
                ch, size, _ = TYPES[code]
                pt[off : off + size] = struct.pack(endian + ch, val)
            data += pt
        data += b"\xab" * row_pad
    return PC2(
        header=make_header(TS, t_ns, frame),
        height=height,
        width=width,
        fields=[PF(name=n, offset=o, datatype=c, count=1) for n, o, c in fields],
        is_bigendian=big,
        point_step=point_step,
        row_step=width * point_step + row_pad,
        data=np.frombuffer(bytes(data), dtype=np.uint8),
        is_dense=dense,
    )


@pytest.mark.parametrize("code", sorted(TYPES))
@pytest.mark.parametrize("big", [False, True])
def test_every_datatype_both_endians(code, big):
    ch, size, vals = TYPES[code]
    # x, y, z of the same datatype, then an intensity FLOAT64, shuffled offsets with padding
    fields = [("z", 0, code), ("x", size + 3, code), ("y", 2 * size + 5, code), ("intensity", 40, 8)]
    step = 56
    rows = [[vals[2], vals[0], vals[1], 7.5], [vals[0], vals[1], vals[2], -1.0]]
    cloud = decode_pointcloud2(_msg(fields, rows, step, big=big), extra=("intensity", "ring"))
    expect = np.array([[vals[0], vals[1], vals[2]], [vals[1], vals[2], vals[0]]], dtype=np.float64)
    if code == 7:
        expect = expect.astype(np.float32).astype(np.float64)
    np.testing.assert_array_equal(cloud.xyz, expect)
    assert cloud.xyz.dtype == np.float64
    np.testing.assert_array_equal(cloud.fields["intensity"], [7.5, -1.0])
    assert "ring" not in cloud.fields  # absent extra field is left out
    assert (cloud.n_total, cloud.n_dropped, cloud.frame_id, cloud.t_ns) == (2, 0, "lidar", 5_000_000_123)


def test_organised_cloud_with_row_padding_and_nan_points():
    nan = float("nan")
    fields = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 16, 4)]
    rows = [
        [1.0, 2.0, 3.0, 10],
        [nan, nan, nan, 0],
        [4.0, 5.0, 6.0, 20],
        [7.0, nan, 9.0, 0],
        [10.0, 11.0, 12.0, 30],
        [13.0, 14.0, 15.0, 40],
    ]
    msg = _msg(fields, rows, 20, height=2, row_pad=6, dense=False)
    assert (msg.height, msg.width, msg.row_step) == (2, 3, 66)
    cloud = decode_pointcloud2(msg, extra=("intensity",))
    np.testing.assert_array_equal(cloud.xyz, [[1, 2, 3], [4, 5, 6], [10, 11, 12], [13, 14, 15]])
    np.testing.assert_array_equal(cloud.fields["intensity"], [10, 20, 30, 40])
    assert (cloud.n_total, cloud.n_dropped, len(cloud)) == (6, 2, 4)


def test_inf_dropped_even_if_message_claims_dense():
    fields = [("x", 0, 8), ("y", 8, 8), ("z", 16, 8)]
    cloud = decode_pointcloud2(_msg(fields, [[1.0, 1.0, float("inf")], [0.5, 0.25, 0.125]], 24, dense=True))
    np.testing.assert_array_equal(cloud.xyz, [[0.5, 0.25, 0.125]])
    assert cloud.n_dropped == 1


def test_bad_messages_raise_naming_the_problem():
    good = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)]
    with pytest.raises(PointCloudError, match=r"/cloud_map.*no field z.*fields: x, y"):
        decode_pointcloud2(_msg(good[:2], [[1.0, 2.0]], 12), source="/cloud_map")
    with pytest.raises(PointCloudError, match="does not fit in point_step 10"):
        decode_pointcloud2(_shrink_step(_msg(good, [[1.0, 2.0, 3.0]], 12)))
    msg = _msg(good, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], 12)
    msg.data = msg.data[:20]
    with pytest.raises(PointCloudError, match="data has 20 bytes, expected at least 24"):
        decode_pointcloud2(msg)
    msg = _msg(good, [[1.0, 2.0, 3.0]], 12)
    msg.fields[0].datatype = 9
    with pytest.raises(PointCloudError, match="field 'x' has datatype 9"):
        decode_pointcloud2(msg)


def _shrink_step(msg):
    msg.point_step = 10
    msg.row_step = 10 * msg.width
    return msg


def test_empty_cloud():
    cloud = decode_pointcloud2(_msg([("x", 0, 7), ("y", 4, 7), ("z", 8, 7)], [], 12))
    assert cloud.xyz.shape == (0, 3) and cloud.n_total == 0


@pytest.mark.parametrize("ros", [1, 2])
@pytest.mark.parametrize("big", [False, True])
def test_encode_decode_roundtrip_through_serialisation(ros, big):
    ts = typestore(ros)
    rng = np.random.default_rng(4)
    xyz = rng.normal(0, 10, (50, 3))
    inten = rng.integers(0, 65535, 50)
    msg = encode_pointcloud2(
        ts,
        xyz,
        t_ns=12_345_678_901,
        frame_id="map",
        fields={"intensity": inten},
        dtypes={"intensity": "uint16"},
        xyz_dtype="float64",
        big_endian=big,
        padding=3,
        height=5,
        row_padding=4,
    )
    typ = "sensor_msgs/msg/PointCloud2"
    raw = ts.serialize_ros1(msg, typ) if ros == 1 else ts.serialize_cdr(msg, typ)
    back = ts.deserialize_ros1(raw, typ) if ros == 1 else ts.deserialize_cdr(raw, typ)
    assert back.point_step == 8 * 3 + 2 + 3 and back.row_step == 10 * back.point_step + 4
    cloud = decode_pointcloud2(back, extra=("intensity",))
    np.testing.assert_array_equal(cloud.xyz, xyz)
    np.testing.assert_array_equal(cloud.fields["intensity"], inten)
    assert cloud.t_ns == 12_345_678_901 and cloud.frame_id == "map"


def test_encode_float32_default_layout():
    msg = encode_pointcloud2(TS, np.array([[1.0, 2.0, 3.0]]))
    assert [(f.name, f.offset, f.datatype) for f in msg.fields] == [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)]
    assert msg.point_step == 12 and msg.is_dense and not msg.is_bigendian
    assert bytes(msg.data) == struct.pack("<fff", 1.0, 2.0, 3.0)
