"""Property tests of the PointCloud2 decoder (roughsense.io.ros.pointcloud2.decode_pointcloud2;
issue 14 item 7). Messages with random field tables (any offset, datatype, count, byte order,
point and row steps, organised or not, data short or long) decode exactly as an independent
per-point ``struct.unpack_from`` reference does — or, when the layout is impossible, raise
PointCloudError on one line naming the message; never another exception. Encoded clouds (every
option of encode_pointcloud2) decode back to their points."""

from __future__ import annotations

import math
import struct
from types import SimpleNamespace

import numpy as np
from hypothesis import event, given
from hypothesis import strategies as st

from roughsense.errors import PointCloudError
from roughsense.io.ros.messages import typestore
from roughsense.io.ros.pointcloud2 import decode_pointcloud2, encode_pointcloud2
from tests.property._settings import bounded

#: datatype code -> struct format character and size
STRUCT = {1: "b", 2: "B", 3: "h", 4: "H", 5: "i", 6: "I", 7: "f", 8: "d"}
SIZE = {k: struct.calcsize(v) for k, v in STRUCT.items()}
U32 = st.integers(0, 2**32 - 1)


@st.composite
def messages(draw):
    """A PointCloud2-shaped object: a consistent layout (sequential or shuffled fields, padding,
    organised rows), then in about half the cases one thing broken or pushed to its limit."""
    height = draw(st.integers(0, 4))
    width = draw(st.integers(0, 12))
    names = ["x", "y", "z"] + draw(
        st.lists(st.sampled_from(["intensity", "t", "ring"]), max_size=3, unique=True)
    )
    if draw(st.booleans()):
        names = draw(st.permutations(names))
    table = []
    off = 0
    for nm in names:
        dt = draw(st.sampled_from([7, 7, 8, 1, 2, 3, 4, 5, 6]))
        count = draw(st.sampled_from([1, 1, 1, 2]))
        table.append(SimpleNamespace(name=nm, offset=off, datatype=dt, count=count))
        off += SIZE[dt] * count + draw(st.sampled_from([0, 0, 1, 3]))
    step = off + draw(st.integers(0, 8))
    row_step = width * step + draw(st.sampled_from([0, 0, 1, 7]))
    need = max(height - 1, 0) * row_step + width * step if height * width else 0
    size = need + draw(st.sampled_from([0, 0, 0, 5]))
    broken = draw(
        st.sampled_from(
            [None] * 5
            + [
                "height",
                "width",
                "offset",
                "datatype",
                "count",
                "step",
                "row_step",
                "size",
                "names",
                "duplicate",
            ]
        )
    )
    if broken == "height":
        height = draw(st.sampled_from([2**31, 2**32 - 1, height + 1]))
    elif broken == "width":
        width = draw(st.sampled_from([2**31, 2**32 - 1, width + 1]))
    elif broken in ("offset", "datatype", "count"):
        f = draw(st.sampled_from(table))
        if broken == "offset":
            f.offset = draw(st.one_of(st.integers(0, step + 8), U32))
        elif broken == "datatype":
            f.datatype = draw(st.one_of(st.just(0), st.integers(9, 255)))
        else:
            f.count = draw(st.one_of(st.just(0), st.integers(2, 5), U32))
    elif broken == "step":
        step = draw(st.one_of(st.integers(0, step), U32))
    elif broken == "row_step":
        row_step = draw(st.one_of(st.integers(0, row_step), U32))
    elif broken == "size":
        size = draw(st.integers(0, need + 8))
    elif broken == "names":
        table = [f for f in table if f.name != draw(st.sampled_from("xyz"))]
    elif broken == "duplicate":
        table.append(SimpleNamespace(**vars(draw(st.sampled_from(table)))))
    seed = draw(st.integers(0, 2**32 - 1))
    if draw(st.booleans()):  # plausible float values (random bytes are mostly huge or NaN)
        data = (
            np.random.default_rng(seed)
            .normal(0, 50, size // 4 + 1)
            .astype("<f4")
            .view(np.uint8)[:size]
            .copy()
        )
    else:
        data = np.random.default_rng(seed).integers(0, 256, size, dtype=np.uint8)
    if broken:
        event(f"broken: {broken}")
    return SimpleNamespace(
        header=SimpleNamespace(frame_id="lidar", stamp=SimpleNamespace(sec=1, nanosec=2)),
        height=height,
        width=width,
        fields=table,
        is_bigendian=draw(st.booleans()),
        point_step=step,
        row_step=row_step,
        data=data,
        is_dense=draw(st.booleans()),
    )


def valid_layout(msg, extra) -> bool:
    """Whether a decoder must accept ``msg`` (the rules of sensor_msgs/PointCloud2)."""
    names = [f.name for f in msg.fields]
    if len(set(names)) != len(names) or not {"x", "y", "z"} <= set(names):
        return False
    n = msg.height * msg.width
    if n == 0:
        return True
    if msg.point_step <= 0 or msg.row_step < msg.width * msg.point_step:
        return False
    if len(msg.data) < (msg.height - 1) * msg.row_step + msg.width * msg.point_step:
        return False
    by = {f.name: f for f in msg.fields}
    for nm in ["x", "y", "z", *extra]:
        f = by.get(nm)
        if f is None:
            continue
        if f.datatype not in STRUCT or f.count < 1 or f.offset + SIZE[f.datatype] * f.count > msg.point_step:
            return False
    return True


def reference(msg, name) -> np.ndarray:
    """The first value of field ``name`` of every point, by struct.unpack_from, as float64."""
    f = next(f for f in msg.fields if f.name == name)
    fmt = (">" if msg.is_bigendian else "<") + STRUCT[f.datatype]
    raw = bytes(msg.data)
    return np.array(
        [
            struct.unpack_from(fmt, raw, r * msg.row_step + c * msg.point_step + f.offset)[0]
            for r in range(msg.height)
            for c in range(msg.width)
        ],
        dtype=np.float64,
    ).reshape(-1)


@bounded(400)
@given(msg=messages(), extra=st.sampled_from([(), ("intensity",), ("t", "ring", "missing")]))
def test_decoder_agrees_with_a_per_point_reference_or_refuses(msg, extra):
    ok = valid_layout(msg, extra)
    try:
        got = decode_pointcloud2(msg, extra=extra, source="/cloud message at 1.5 s")
    except PointCloudError as e:
        msg_text = str(e)
        assert msg_text.startswith("/cloud message at 1.5 s: ") and "\n" not in msg_text, msg_text
        assert not ok, f"a valid layout refused: {msg_text}"
        event("refused")
        return
    assert ok, "an impossible layout decoded"
    n = msg.height * msg.width
    assert got.n_total == n and got.frame_id == "lidar" and got.t_ns == 1_000_000_002
    if n == 0:
        assert got.xyz.shape == (0, 3)
        return
    event("decoded")
    ref = np.column_stack([reference(msg, c) for c in "xyz"])
    finite = np.isfinite(ref).all(axis=1)
    assert got.n_dropped == int((~finite).sum())
    np.testing.assert_array_equal(got.xyz, ref[finite])
    for nm in extra:
        if any(f.name == nm for f in msg.fields):
            col = got.fields[nm]
            first = col if col.ndim == 1 else col[:, 0]
            np.testing.assert_array_equal(first, reference(msg, nm)[finite])
        else:
            assert nm not in got.fields


@bounded(100)
@given(
    n_rows=st.integers(1, 4),
    width=st.integers(1, 10),
    xyz_dtype=st.sampled_from(["float32", "float64"]),
    big=st.booleans(),
    padding=st.integers(0, 9),
    row_padding=st.integers(0, 9),
    nans=st.integers(0, 3),
    seed=st.integers(0, 2**32 - 1),
    ros=st.sampled_from([1, 2]),
)
def test_encoded_clouds_decode_back(n_rows, width, xyz_dtype, big, padding, row_padding, nans, seed, ros):
    rng = np.random.default_rng(seed)
    n = n_rows * width
    xyz = rng.normal(0, 30, (n, 3)).astype(xyz_dtype).astype(np.float64)
    bad = rng.choice(n, min(nans, n), replace=False)
    xyz[bad, rng.integers(0, 3, bad.size)] = rng.choice([np.nan, np.inf, -np.inf], bad.size)
    inten = rng.integers(0, 65535, n).astype(np.uint16)
    ts = typestore(ros)
    msg = encode_pointcloud2(
        ts,
        xyz,
        t_ns=5,
        fields={"intensity": inten},
        dtypes={"intensity": "uint16"},
        xyz_dtype=xyz_dtype,
        big_endian=big,
        padding=padding,
        height=n_rows,
        row_padding=row_padding,
    )
    # through the wire format too: serialised and deserialised by rosbags
    if ros == 2:
        msg = ts.deserialize_cdr(
            ts.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"), "sensor_msgs/msg/PointCloud2"
        )
    got = decode_pointcloud2(msg, extra=("intensity",))
    keep = np.isfinite(xyz).all(axis=1)
    np.testing.assert_array_equal(got.xyz, xyz[keep])
    np.testing.assert_array_equal(got.fields["intensity"], inten[keep])
    assert got.n_dropped == n - keep.sum() and got.n_total == n and math.isclose(got.t_ns, 5)
