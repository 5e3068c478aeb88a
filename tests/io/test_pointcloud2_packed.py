"""The one-copy x, y, z path of decode_pointcloud2 (consecutive fields of one type) gives exactly
what a numpy structured dtype built from the field table gives, for every layout it takes and for
those it leaves to the field-by-field path (x, y, z out of order, mixed types)."""

from __future__ import annotations

import numpy as np
import pytest

from roughsense.io.ros.messages import make_header, typestore
from roughsense.io.ros.pointcloud2 import DATATYPES, decode_pointcloud2

TS = typestore(2)
PF = TS.types["sensor_msgs/msg/PointField"]
PC2 = TS.types["sensor_msgs/msg/PointCloud2"]
CODE = {np.dtype(v).name: k for k, v in DATATYPES.items()}


def _cloud(layout, step, n=600, height=1, row_pad=0, big=False, nan_every=0, seed=0):
    """A message of ``layout`` [(name, offset, dtype name)] with seeded values, and the expected
    (n, 3) float64 points (rows with a non-finite coordinate left out), read independently through
    a structured dtype."""
    rng = np.random.default_rng(seed)
    order = ">" if big else "<"
    dt = np.dtype(
        {
            "names": [f[0] for f in layout],
            "formats": [np.dtype(f[2]).newbyteorder(order) for f in layout],
            "offsets": [f[1] for f in layout],
            "itemsize": step,
        }
    )
    raw = rng.integers(0, 256, n * step, dtype=np.uint8)  # padding bytes are garbage
    rec = raw.view(dt)
    for name, _, t in layout:
        kind = np.dtype(t).kind
        v = rng.normal(0, 50, n) if kind == "f" else rng.integers(-100 if kind == "i" else 0, 100, n)
        if kind == "f" and nan_every and name in "xyz":
            v[:: nan_every + ("xyz".index(name))] = np.nan if name != "y" else np.inf
        rec[name] = v
    width = n // height
    rows = raw.reshape(height, width * step)
    if row_pad:
        rows = np.concatenate([rows, np.full((height, row_pad), 0xAB, np.uint8)], axis=1)
    msg = PC2(
        header=make_header(TS, 1_000, "map"),
        height=height,
        width=width,
        fields=[PF(name=nm, offset=o, datatype=CODE[np.dtype(t).name], count=1) for nm, o, t in layout],
        is_bigendian=big,
        point_step=step,
        row_step=width * step + row_pad,
        data=np.ascontiguousarray(rows).reshape(-1),
        is_dense=not nan_every,
    )
    xyz = np.column_stack([rec[c].astype(np.float64) for c in "xyz"])
    return msg, xyz[np.isfinite(xyz).all(axis=1)]


CASES = {
    "float32 packed (every driver)": ([("x", 0, "float32"), ("y", 4, "float32"), ("z", 8, "float32")], 16),
    "float64 with intensity": (
        [("x", 0, "float64"), ("y", 8, "float64"), ("z", 16, "float64"), ("intensity", 24, "float32")],
        32,
    ),
    "offset and padding": (
        [("ring", 0, "uint16"), ("x", 4, "float32"), ("y", 8, "float32"), ("z", 12, "float32")],
        22,
    ),
    "int16 packed": ([("x", 2, "int16"), ("y", 4, "int16"), ("z", 6, "int16")], 8),
    "out of order (field by field)": ([("z", 0, "float32"), ("y", 4, "float32"), ("x", 8, "float32")], 12),
    "mixed types (field by field)": ([("x", 0, "float32"), ("y", 4, "float32"), ("z", 8, "float64")], 16),
}


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize(
    "big, height, row_pad, nan_every", [(False, 1, 0, 0), (True, 1, 0, 0), (False, 4, 6, 0), (False, 3, 0, 7)]
)
def test_decode_equals_structured_dtype(name, big, height, row_pad, nan_every):
    layout, step = CASES[name]
    if nan_every and not all(np.dtype(t).kind == "f" for n, _, t in layout if n in "xyz"):
        pytest.skip("integer coordinates have no NaN")
    msg, want = _cloud(layout, step, height=height, row_pad=row_pad, big=big, nan_every=nan_every)
    got = decode_pointcloud2(msg)
    assert got.xyz.dtype == np.float64 and got.xyz.flags.c_contiguous
    assert np.array_equal(got.xyz, want)
    assert got.n_total == 600 and got.n_dropped == 600 - len(want)
    if nan_every:
        assert got.n_dropped > 100


@pytest.mark.parametrize("layout", ["float32 packed (every driver)", "offset and padding"])
def test_a_signalling_nan_decodes_to_nan_without_a_warning(layout):
    """float32 0x7fa00000 is a signalling NaN: the cast to float64 gives NaN, no RuntimeWarning
    reaches the user, and the point is dropped and counted like any non-finite one."""
    import warnings

    fields, step = CASES[layout]
    msg, xyz = _cloud(fields, step, n=50)
    off = {f[0]: f[1] for f in fields}["x"]
    data = np.array(msg.data, copy=True)
    data[step * 7 + off : step * 7 + off + 4] = np.frombuffer(
        np.array([0x7FA00000], "<u4").tobytes(), np.uint8
    )
    msg.data = data
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = decode_pointcloud2(msg)
    assert out.n_dropped == 1 and out.xyz.shape == (49, 3)
    np.testing.assert_array_equal(out.xyz, np.delete(xyz, 7, axis=0))
