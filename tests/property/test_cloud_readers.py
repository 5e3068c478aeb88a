"""Property tests of the cloud readers (roughsense.io.clouds.read_cloud, io.cloud_reader; issue 14
items 1 and 7): PLY / PCD, binary and ASCII, written by hand (an independent writer: NumPy
records, ``%.17g`` text) and by Open3D, read back equal; then truncated, over- or under-claimed,
given a text line, bit-flipped, cut and spliced. Every damaged file either reads to exactly the
point count its (damaged) header declares, with finite values and no phantom point, or raises
InputFileError / PointCloudError on one line naming the file — never another exception."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from roughsense.errors import InputFileError, PointCloudError
from roughsense.io.clouds import read_cloud
from tests.property._settings import bounded

o3d = pytest.importorskip("open3d")

PLY_NAMES = {"f4": "float", "f8": "double", "i4": "int", "i2": "short", "u1": "uchar"}
PCD_TYPES = {"f4": ("F", 4), "f8": ("F", 8), "i4": ("I", 4), "i2": ("I", 2), "u1": ("U", 1)}
#: how a cloud is written: (suffix, encoding, writer)
KINDS = [
    ("ply", "binary_little_endian", "hand"),
    ("ply", "binary_big_endian", "hand"),
    ("ply", "ascii", "hand"),
    ("pcd", "binary", "hand"),
    ("pcd", "ascii", "hand"),
    ("ply", "binary", "open3d"),
    ("ply", "ascii", "open3d"),
    ("pcd", "binary", "open3d"),
    ("pcd", "ascii", "open3d"),
    ("pcd", "binary_compressed", "open3d"),
]


@st.composite
def clouds(draw, max_points: int = 40):
    """Points away from the origin (coordinates in [1, 1000] m or their negatives) exactly
    representable in the drawn x, y, z type; an extra property or not."""
    n = draw(st.integers(1, max_points))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(KINDS))
    code = "f4" if kind[2] == "open3d" else draw(st.sampled_from(sorted(PLY_NAMES)))
    mag = rng.uniform(1.0, 1000.0 if code[0] == "f" else 100.0, (n, 3))
    pts = mag * rng.choice([-1.0, 1.0], (n, 3)) if code != "u1" else mag
    pts = np.round(pts) if code[0] in "iu" else pts
    if (
        kind[2] == "open3d" and kind[1] == "ascii"
    ):  # Open3D writes ASCII PLY with 6 digits (%g), PCD as float32
        pts = np.round(np.clip(pts, -99.0, 99.0) * 8) / 8
    pts = pts.astype(code).astype(np.float64)
    extra = draw(st.booleans()) and kind[2] == "hand"
    return kind, code, pts, extra


def write_hand(path: Path, kind, code: str, pts: np.ndarray, extra: bool) -> None:
    suffix, enc, _ = kind
    n = len(pts)
    names = ["x", "y", "z"] + (["intensity"] if extra else [])
    codes = [code] * 3 + (["u1"] if extra else [])
    ext = np.arange(n) % 200 + 1
    if suffix == "ply":
        head = f"ply\nformat {enc} 1.0\ncomment hand-written\nelement vertex {n}\n"
        head += "".join(f"property {PLY_NAMES[c]} {nm}\n" for nm, c in zip(names, codes)) + "end_header\n"
    else:
        head = (
            "# .PCD v0.7\nVERSION 0.7\nFIELDS "
            + " ".join(names)
            + "\nSIZE "
            + " ".join(str(PCD_TYPES[c][1]) for c in codes)
            + "\nTYPE "
            + " ".join(PCD_TYPES[c][0] for c in codes)
            + "\nCOUNT "
            + " ".join("1" for _ in names)
            + f"\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {enc}\n"
        )
    if enc == "ascii":
        cols = [pts[:, 0], pts[:, 1], pts[:, 2]] + ([ext] if extra else [])
        fmt = ["%d" if c[0] in "iu" else "%.17g" for c in codes]
        body = "".join(" ".join(f % v for f, v in zip(fmt, row)) + "\n" for row in zip(*cols))
        path.write_bytes(head.encode() + body.encode())
        return
    order = ">" if enc == "binary_big_endian" else "<"
    rec = np.zeros(n, [(nm, order + c) for nm, c in zip(names, codes)])
    for k, c in enumerate("xyz"):
        rec[c] = pts[:, k]
    if extra:
        rec["intensity"] = ext
    path.write_bytes(head.encode() + rec.tobytes())


def write(tmp: Path, cloud, name: str = "cloud") -> Path:
    kind, code, pts, extra = cloud
    path = tmp / f"{name}.{kind[0]}"
    if kind[2] == "hand":
        write_hand(path, kind, code, pts, extra)
    else:
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        ok = o3d.io.write_point_cloud(
            str(path), pcd, write_ascii=kind[1] == "ascii", compressed=kind[1] == "binary_compressed"
        )
        assert ok
    return path


def declared(data: bytes, suffix: str) -> int | None:
    """The point count the header of ``data`` declares (None if it has none we can parse): the
    first ``element vertex N`` of a PLY; the last POINTS (else WIDTH x HEIGHT) before a PCD's DATA
    line (lines split as ``str.split`` does: control characters such as 0x1d are blanks)."""
    if suffix == "ply":
        head = data[: data.find(b"end_header")].decode("ascii", "replace")
        m = re.search(r"(?m)^element vertex (\d+)\s*$", head)
        return int(m.group(1)) if m else None
    keys: dict = {}
    for raw in data.split(b"\n"):
        w = raw.decode("ascii", "replace").split()
        if not w or w[0].startswith("#"):
            continue
        if w[0] == "DATA":
            break
        keys[w[0]] = w[1:]
    if keys.get("POINTS"):
        return int(keys["POINTS"][0])
    if keys.get("WIDTH"):
        return int(keys["WIDTH"][0]) * int((keys.get("HEIGHT") or ["1"])[0])
    return None


def read_or_refuse(path: Path):
    """read_cloud's result, or None when it refused the file the way it must (one line naming it)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return read_cloud(path)
    except (InputFileError, PointCloudError) as e:
        msg = str(e)
        assert str(path) in msg, msg
        assert "\n" not in msg, msg
        event(f"refused: {type(e).__name__}")
        return None


def body_start(data: bytes, suffix: str) -> int:
    marker = b"end_header" if suffix == "ply" else b"\nDATA"
    return data.index(b"\n", data.index(marker) + 1) + 1


# ------------------------------------------------------------------------------------ round trips
@bounded(60)
@given(cloud=clouds())
def test_written_clouds_read_back_equal(tmp_path_factory, cloud):
    tmp = tmp_path_factory.mktemp("rt")
    path = write(tmp, cloud)
    got = read_cloud(path)
    _, _, pts, _ = cloud
    assert got.n_read == len(pts) and got.n_dropped == 0
    np.testing.assert_array_equal(got.points, pts)


# ------------------------------------------------------------------- damage that keeps the values
def _structural(draw, data: bytes, suffix: str, ascii: bool) -> bytes:
    start = body_start(data, suffix)
    how = draw(st.sampled_from(["cut", "count"] + (["text_line"] if ascii else [])))
    if how == "cut":
        return data[: draw(st.integers(0, len(data) - 1))]
    if how == "count":
        n = declared(data, suffix)
        new = draw(st.one_of(st.integers(0, 2 * n + 2), st.sampled_from([2**31, 2**32 + 1, 2**63, 10**40])))
        if suffix == "ply":
            return data.replace(f"element vertex {n}\n".encode(), f"element vertex {new}\n".encode(), 1)
        return data.replace(f"WIDTH {n}\n".encode(), f"WIDTH {new}\n".encode(), 1).replace(
            f"POINTS {n}\n".encode(), f"POINTS {new}\n".encode(), 1
        )
    line = draw(st.sampled_from([b"scan 17 lost", b"nan", b"--", b"1e400 x", b"\xff\xfe", b"#", b"x y z"]))
    cuts = [start] + [i + 1 for i in range(start, len(data)) if data[i] == 10]
    at = draw(st.sampled_from(cuts))
    return data[:at] + line + b"\n" + data[at:]


@bounded(120)
@given(cloud=clouds(), data=st.data())
def test_cut_overclaimed_or_text_damaged_files_never_give_phantom_points(tmp_path_factory, cloud, data):
    """Truncated at any byte, the vertex count edited, a text line inserted between the rows of
    an ASCII file: the result is the declared number of the file's own points, or a one-line
    refusal. (Bytes spliced into binary data shift the values: the general test below.)"""
    tmp = tmp_path_factory.mktemp("st")
    src = write(tmp, cloud, "src").read_bytes()
    suffix = cloud[0][0]
    damaged = _structural(data.draw, src, suffix, cloud[0][1] == "ascii")
    path = tmp / f"damaged.{suffix}"
    path.write_bytes(damaged)
    got = read_or_refuse(path)
    if got is None:
        return
    n = declared(damaged, suffix)
    assert got.n_read == n and got.n_dropped == 0
    # every point is one of the cloud's own (no padding at the origin, no uninitialised memory)
    own = {tuple(r) for r in cloud[2]}
    assert all(tuple(r) in own for r in got.points)
    assert not (got.points == 0).all(axis=1).any()


# -------------------------------------------------------------------------------- any damage at all
@st.composite
def mutated(draw, data: bytes, body: int = 0) -> bytes:
    """``data`` with 1 to 4 bit flips, byte changes, deletions, duplications, insertions or cuts;
    at offsets from ``body`` on in half of the cases (Hypothesis favours small offsets: the header)."""
    buf = bytearray(data)
    lo = body if body and draw(st.booleans()) else 0
    for _ in range(draw(st.integers(1, 4))):
        if len(buf) <= lo:
            break
        how = draw(st.sampled_from(["flip", "xor_byte", "delete", "duplicate", "insert", "cut"]))
        i = draw(st.integers(lo, len(buf) - 1))
        if how == "flip":
            buf[i] ^= 1 << draw(st.integers(0, 7))
        elif how == "xor_byte":
            buf[i] ^= draw(st.integers(1, 255))
        elif how == "delete":
            del buf[i : i + draw(st.integers(1, 64))]
        elif how == "duplicate":
            buf[i:i] = buf[i : i + draw(st.integers(1, 64))]
        elif how == "insert":
            buf[i:i] = draw(st.binary(min_size=1, max_size=16))
        else:
            del buf[i:]
    return bytes(buf)


@bounded(200)
@given(cloud=clouds(max_points=20), data=st.data())
def test_mutated_files_read_to_the_header_count_or_are_refused(tmp_path_factory, cloud, data):
    tmp = tmp_path_factory.mktemp("mu")
    src = write(tmp, cloud, "src").read_bytes()
    suffix = cloud[0][0]
    damaged = data.draw(mutated(src, body_start(src, suffix)))
    path = tmp / f"damaged.{suffix}"
    path.write_bytes(damaged)
    got = read_or_refuse(path)
    if got is None:
        return
    assert got.points.dtype == np.float64 and got.points.ndim == 2 and got.points.shape[1] == 3
    assert np.isfinite(got.points).all()
    assert got.n_read == declared(damaged, suffix) == got.points.shape[0] + got.n_dropped


# ------------------------------------------------------------------------------------------ .npy
@bounded(60)
@given(
    arr=st.one_of(
        st.builds(
            lambda n, s: np.random.default_rng(s).normal(0, 10, (n, 3)),
            st.integers(1, 30),
            st.integers(0, 99),
        ),
        st.builds(lambda n: np.array(["a"] * n), st.integers(1, 5)),
        st.builds(lambda n: np.zeros((n, 2)), st.integers(0, 5)),
        st.builds(lambda n: np.zeros(n, [("x", "f4"), ("y", "f4"), ("z", "f4")]), st.integers(1, 5)),
        st.builds(lambda n: np.full((n, 3), np.nan), st.integers(1, 5)),
    ),
    data=st.data(),
)
def test_npy_arrays_and_their_mutations(tmp_path_factory, arr, data):
    tmp = tmp_path_factory.mktemp("npy")
    path = tmp / "cloud.npy"
    np.save(path, arr)
    raw = path.read_bytes()
    if data.draw(st.booleans()):
        path.write_bytes(data.draw(mutated(raw)))
    got = read_or_refuse(path)
    if got is not None:
        assert np.isfinite(got.points).all() and got.points.shape[1] == 3 and len(got.points) >= 1
