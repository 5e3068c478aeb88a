"""Decode and encode ``sensor_msgs/PointCloud2`` without ROS.

Decoding reads the message's own field table: every field's ``offset``, ``datatype`` (INT8 …
FLOAT64) and ``count``, the ``point_step`` (which may include padding), ``row_step`` and
``height`` (organised clouds; rows may carry padding past ``width * point_step``), and
``is_bigendian``. Points whose x, y or z is not finite (NaN "no return" points of organised
clouds, ``is_dense = false``) are dropped and counted — whatever ``is_dense`` claims.

    >>> cloud = decode_pointcloud2(msg, extra=("intensity",))
    >>> cloud.xyz.shape, cloud.n_dropped, cloud.fields["intensity"].shape
    ((n, 3), 12, (n,))

Encoding builds a message object of a rosbags typestore (see :mod:`roughsense.io.ros.messages`)::

    >>> msg = encode_pointcloud2(typestore(2), xyz, t_ns=..., frame_id="map",
    ...                          fields={"intensity": values}, dtypes={"intensity": "uint16"})
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from roughsense.errors import PointCloudError
from roughsense.io.ros.messages import make_header, stamp_ns

#: PointField datatype code -> numpy type (sensor_msgs/PointField constants).
DATATYPES: dict[int, np.dtype] = {
    1: np.dtype(np.int8),
    2: np.dtype(np.uint8),
    3: np.dtype(np.int16),
    4: np.dtype(np.uint16),
    5: np.dtype(np.int32),
    6: np.dtype(np.uint32),
    7: np.dtype(np.float32),
    8: np.dtype(np.float64),
}
#: PointField datatype names.
DATATYPE_NAMES: dict[int, str] = {
    1: "INT8",
    2: "UINT8",
    3: "INT16",
    4: "UINT16",
    5: "INT32",
    6: "UINT32",
    7: "FLOAT32",
    8: "FLOAT64",
}
_CODE_OF: dict[str, int] = {np.dtype(v).name: k for k, v in DATATYPES.items()}


@dataclass(frozen=True)
class DecodedCloud:
    """A decoded PointCloud2: finite points only.

    ``xyz`` float64 (n, 3) [m]; ``fields`` extra fields float64, shape (n,) (or (n, count) for a
    field with count > 1); ``n_total`` points in the message (height × width); ``n_dropped``
    points dropped because x, y or z was not finite; ``frame_id`` and ``t_ns`` from the header.
    """

    xyz: np.ndarray
    fields: dict = field(default_factory=dict)
    n_total: int = 0
    n_dropped: int = 0
    frame_id: str = ""
    t_ns: int = 0

    def __len__(self) -> int:
        return int(self.xyz.shape[0])


def field_table(msg) -> list[tuple[str, int, int, int]]:
    """``[(name, offset, datatype, count), ...]`` of a PointCloud2 message."""
    return [(str(f.name), int(f.offset), int(f.datatype), int(f.count)) for f in msg.fields]


def decode_pointcloud2(
    msg, extra: tuple[str, ...] | list[str] = (), source: str = "PointCloud2"
) -> DecodedCloud:
    """Decode x, y, z (and the ``extra`` fields that exist) of a PointCloud2 message to float64.

    ``source`` names the message in errors (e.g. ``"/cloud_map message at 12.3 s"``). Raises
    :class:`~roughsense.errors.PointCloudError` if the message is inconsistent (no x/y/z field, a
    field outside the point, unknown datatype, data shorter than height × row_step, …). Extra
    fields that the message lacks are left out of ``fields``.
    """
    height, width = int(msg.height), int(msg.width)
    step, row_step = int(msg.point_step), int(msg.row_step)
    order: Literal["<", ">"] = ">" if bool(msg.is_bigendian) else "<"
    table = field_table(msg)
    names = [t[0] for t in table]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise PointCloudError(f"{source}: duplicate field name(s) {dup} in the field table")
    by_name = {t[0]: t for t in table}
    missing = [n for n in ("x", "y", "z") if n not in by_name]
    if missing:
        raise PointCloudError(
            f"{source}: no field {'/'.join(missing)} in the field table "
            # names escaped: a damaged message's name may hold a newline (the error is one line)
            f"(fields: {', '.join(repr(n)[1:-1] for n in names) or 'none'}); expected x, y, z"
        )
    n = height * width
    data = msg.data
    buf = (
        np.frombuffer(data, dtype=np.uint8)
        if not isinstance(data, np.ndarray)
        else data.reshape(-1).view(np.uint8)
    )
    if n == 0:
        return DecodedCloud(np.zeros((0, 3)), {}, 0, 0, _frame(msg), _stamp(msg))
    if step <= 0:
        raise PointCloudError(f"{source}: point_step = {step}, expected > 0")
    if row_step < width * step:
        raise PointCloudError(f"{source}: row_step = {row_step} < width * point_step = {width} * {step}")
    need = (height - 1) * row_step + width * step
    if buf.size < need:
        raise PointCloudError(
            f"{source}: data has {buf.size} bytes, expected at least {need} "
            f"(height {height}, width {width}, point_step {step}, row_step {row_step})"
        )
    wanted = ["x", "y", "z"] + [e for e in extra if e in by_name and e not in ("x", "y", "z")]
    for name in wanted:
        _, off, dt, count = by_name[name]
        if dt not in DATATYPES:
            raise PointCloudError(
                f"{source}: field '{name}' has datatype {dt}, expected 1..8 (INT8..FLOAT64)"
            )
        if count < 1:
            raise PointCloudError(f"{source}: field '{name}' has count {count}, expected >= 1")
        if off < 0 or off + DATATYPES[dt].itemsize * count > step:
            raise PointCloudError(
                f"{source}: field '{name}' (offset {off}, {DATATYPE_NAMES[dt]} x {count}) "
                f"does not fit in point_step {step}"
            )
    # one strided view per field: rows at row_step, points at point_step
    base = np.ascontiguousarray(buf[:need]) if not buf.flags.c_contiguous else buf

    def column(name: str) -> np.ndarray:
        _, off, dt, count = by_name[name]
        dtype = DATATYPES[dt].newbyteorder(order)
        shape: tuple[int, ...] = (height, width) + ((count,) if count > 1 else ())
        strides: tuple[int, ...] = (row_step, step) + ((dtype.itemsize,) if count > 1 else ())
        view = np.ndarray(shape=shape, dtype=dtype, buffer=base, offset=off, strides=strides)
        with np.errstate(invalid="ignore"):  # a signalling NaN becomes NaN without a warning
            return view.reshape((n,) + shape[2:]).astype(np.float64)

    xyz = _xyz_packed(base, by_name, order, height, width, step, row_step)
    cols = {name: column(name) for name in wanted if xyz is None or name not in ("x", "y", "z")}
    if xyz is None:
        for c in ("x", "y", "z"):
            if cols[c].ndim > 1:  # count > 1 for a coordinate: use the first element
                cols[c] = cols[c][:, 0]
        xyz = np.column_stack([cols["x"], cols["y"], cols["z"]])
    # min and max propagate NaN and see inf: two fast reductions instead of a mask when every
    # point is finite (the usual map); the mask only when some are not
    if np.isfinite(xyz.min()) and np.isfinite(xyz.max()):
        ok, n_drop = None, 0
    else:
        ok = np.isfinite(xyz).all(axis=1)
        n_drop = int(n - np.count_nonzero(ok))
    if n_drop:
        xyz = xyz[ok]
    extras = {k: (v[ok] if n_drop else v) for k, v in cols.items() if k not in ("x", "y", "z")}
    return DecodedCloud(np.ascontiguousarray(xyz), extras, n, n_drop, _frame(msg), _stamp(msg))


def _xyz_packed(base, by_name, order, height, width, step, row_step) -> np.ndarray | None:
    """x, y, z as one (n, 3) float64 array in one strided copy when they are consecutive fields
    of one datatype (x at offset o, y at o + size, z at o + 2 size; what every driver and SLAM
    node publishes), else None (then each field is read on its own). Rows padded past
    ``width * point_step`` are read row by row through the same view."""
    fx, fy, fz = by_name["x"], by_name["y"], by_name["z"]
    dt = fx[2]
    if not (fy[2] == dt == fz[2] and fx[3] == fy[3] == fz[3] == 1):
        return None
    size = DATATYPES[dt].itemsize
    off = fx[1]
    if fy[1] != off + size or fz[1] != off + 2 * size:
        return None
    dtype = DATATYPES[dt].newbyteorder(order)
    view = np.ndarray(
        shape=(height, width, 3), dtype=dtype, buffer=base, offset=off, strides=(row_step, step, size)
    )
    with np.errstate(invalid="ignore"):  # a signalling NaN becomes NaN without a warning
        return view.astype(np.float64).reshape(height * width, 3)


def _frame(msg) -> str:
    hdr = getattr(msg, "header", None)
    return str(getattr(hdr, "frame_id", "")) if hdr is not None else ""


def _stamp(msg) -> int:
    hdr = getattr(msg, "header", None)
    return stamp_ns(hdr.stamp) if hdr is not None else 0


def encode_pointcloud2(
    ts,
    xyz,
    t_ns: int = 0,
    frame_id: str = "map",
    fields: dict | None = None,
    dtypes: dict | None = None,
    xyz_dtype: str = "float32",
    big_endian: bool = False,
    padding: int = 0,
    height: int = 1,
    row_padding: int = 0,
    is_dense: bool | None = None,
):
    """A ``sensor_msgs/msg/PointCloud2`` message of typestore ``ts`` holding points ``xyz`` (n, 3).

    ``fields``: extra per-point fields ``{name: (n,) array}``, typed by ``dtypes`` (numpy names:
    ``"uint16"``, …; default float32). ``xyz_dtype``: ``"float32"`` (what drivers publish) or
    ``"float64"``. ``padding`` bytes are appended to each point, ``row_padding`` bytes to each row;
    ``height`` > 1 makes an organised cloud (n must be divisible by it). ``is_dense`` defaults to
    "all xyz finite". Fields are laid out in order x, y, z, extras, each aligned to its size.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise PointCloudError(f"encode_pointcloud2: points must have shape (n, 3), got {xyz.shape}")
    n = xyz.shape[0]
    fields = dict(fields or {})
    dtypes = dict(dtypes or {})
    if height < 1 or n % height:
        raise PointCloudError(f"encode_pointcloud2: {n} points cannot be arranged in {height} rows")
    width = n // height
    order = ">" if big_endian else "<"
    names, formats, offsets = [], [], []
    off = 0
    for name, dt in [("x", xyz_dtype), ("y", xyz_dtype), ("z", xyz_dtype)] + [
        (k, dtypes.get(k, "float32")) for k in fields
    ]:
        d = np.dtype(dt)
        if d.name not in _CODE_OF:
            raise PointCloudError(
                f"encode_pointcloud2: field '{name}' dtype {d.name} is not a PointField datatype"
            )
        off = (off + d.itemsize - 1) // d.itemsize * d.itemsize
        names.append(name)
        formats.append(d.newbyteorder(order))
        offsets.append(off)
        off += d.itemsize
    step = off + int(padding)
    rec = np.zeros(
        n, dtype=np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": step})
    )
    rec["x"], rec["y"], rec["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    for k, v in fields.items():
        v = np.asarray(v)
        if v.shape != (n,):
            raise PointCloudError(f"encode_pointcloud2: field '{k}' has shape {v.shape}, expected ({n},)")
        rec[k] = v
    raw = rec.view(np.uint8).reshape(height, width * step)
    if row_padding:
        raw = np.concatenate([raw, np.zeros((height, int(row_padding)), np.uint8)], axis=1)
    Field = ts.types["sensor_msgs/msg/PointField"]
    pf = [
        Field(name=nm, offset=o, datatype=_CODE_OF[np.dtype(f).name], count=1)
        for nm, f, o in zip(names, formats, offsets)
    ]
    dense = bool(np.isfinite(xyz).all()) if is_dense is None else bool(is_dense)
    return ts.types["sensor_msgs/msg/PointCloud2"](
        header=make_header(ts, t_ns, frame_id),
        height=height,
        width=width,
        fields=pf,
        is_bigendian=bool(big_endian),
        point_step=step,
        row_step=width * step + int(row_padding),
        data=np.ascontiguousarray(raw).reshape(-1),
        is_dense=dense,
    )


__all__ = [
    "DecodedCloud",
    "decode_pointcloud2",
    "encode_pointcloud2",
    "encode_layout",
    "field_table",
    "DATATYPES",
    "DATATYPE_NAMES",
]


def encode_layout(
    ts,
    columns: dict,
    layout: list,
    point_step: int,
    t_ns: int = 0,
    frame_id: str = "sensor",
    height: int = 1,
    big_endian: bool = False,
    is_dense: bool = False,
):
    """A PointCloud2 of typestore ``ts`` with an explicit field table, as a driver lays it out.

    ``layout``: ``[(name, offset, numpy dtype name), ...]`` (e.g. Ouster's ``("t", 20, "uint32")``);
    ``columns``: ``{name: (n,) values}`` for every field of the layout; bytes not covered by a
    field (padding) are zero. ``height`` > 1 makes an organised cloud (rows of n / height points).
    """
    n = len(next(iter(columns.values())))
    if height < 1 or n % height:
        raise PointCloudError(f"encode_layout: {n} points cannot be arranged in {height} rows")
    order = ">" if big_endian else "<"
    names = [f[0] for f in layout]
    dt = np.dtype(
        {
            "names": names,
            "formats": [np.dtype(f[2]).newbyteorder(order) for f in layout],
            "offsets": [int(f[1]) for f in layout],
            "itemsize": int(point_step),
        }
    )
    rec = np.zeros(n, dtype=dt)
    for name in names:
        rec[name] = np.asarray(columns[name])
    Field = ts.types["sensor_msgs/msg/PointField"]
    pf = [Field(name=nm, offset=int(o), datatype=_CODE_OF[np.dtype(d).name], count=1) for nm, o, d in layout]
    return ts.types["sensor_msgs/msg/PointCloud2"](
        header=make_header(ts, t_ns, frame_id),
        height=int(height),
        width=n // int(height),
        fields=pf,
        is_bigendian=bool(big_endian),
        point_step=int(point_step),
        row_step=n // int(height) * int(point_step),
        data=rec.view(np.uint8).reshape(-1).copy(),
        is_dense=bool(is_dense),
    )
