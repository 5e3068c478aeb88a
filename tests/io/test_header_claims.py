"""Headers that under- or over-claim their points (issue 14 item 1, found by fuzz/redteam.py):
a binary PLY / PCD or a LAS file whose header declares fewer points than its data hold gave a map
of part of the cloud with exit 0; a LAZ file with variable-size chunks had no check of its
header's count against its chunk table (2**32 points declared). Each is now a one-line
InputFileError naming the file; a few stray bytes (less than a point) are still only a warning."""

from __future__ import annotations

import io
import struct

import numpy as np
import pytest

from roughsense.errors import InputFileError
from roughsense.io.clouds import read_cloud
from roughsense.io.las import read_las, write_las

N = 500


def _pts(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-5, 5, (N, 3))


def _ply(path, pts, declared=None, prop="double") -> bytes:
    head = (
        f"ply\nformat binary_little_endian 1.0\nelement vertex {declared or len(pts)}\n"
        f"property {prop} x\nproperty {prop} y\nproperty {prop} z\nend_header\n"
    )
    path.write_bytes(head.encode() + np.ascontiguousarray(pts, "<f8").tobytes())
    return path


def _refused(path, *words):
    with pytest.raises(InputFileError) as e:
        read_cloud(path)
    msg = str(e.value)
    assert str(path) in msg and "\n" not in msg
    for w in words:
        assert w in msg, msg
    return msg


def test_ply_header_under_claiming_is_refused(tmp_path):
    p = _ply(tmp_path / "half.ply", _pts(), declared=N // 2)
    msg = _refused(p, f"declares {N // 2} points", f"{N // 2 * 24} bytes ({N // 2} points' worth)")
    assert "under-claims" in msg


def test_ply_header_with_a_narrower_type_is_refused(tmp_path):
    """Doubles declared as floats: N floats read from the first half, the rest ignored."""
    p = _ply(tmp_path / "float.ply", _pts(), prop="float")
    _refused(p, f"declares {N} points", f"{N * 12} bytes ({N} points' worth)")


def test_pcd_header_under_claiming_is_refused(tmp_path):
    pts = _pts(1)
    k = N - 10
    head = (
        f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {k}\n"
        f"HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {k}\nDATA binary\n"
    )
    p = tmp_path / "m.pcd"
    p.write_bytes(head.encode() + pts.astype("<f8").tobytes())
    _refused(p, f"declares {k} points", "(10 points' worth)")


def test_ascii_ply_with_rows_past_the_count_is_refused(tmp_path):
    pts = _pts(2)
    head = f"ply\nformat ascii 1.0\nelement vertex {N - 3}\nproperty double x\nproperty double y\nproperty double z\nend_header\n"
    p = tmp_path / "a.ply"
    p.write_text(head + "".join(f"{x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in pts))
    _refused(p, f"declares {N - 3} points", "3 rows more")


def test_a_few_stray_bytes_are_only_a_warning(tmp_path):
    pts = _pts(3)
    p = _ply(tmp_path / "s.ply", pts)
    with open(p, "ab") as fh:
        fh.write(b"\n\n")
    with pytest.warns(UserWarning, match="2 bytes past the 500 points"):
        cf = read_cloud(p)
    np.testing.assert_array_equal(cf.points, pts)


def test_las_header_under_claiming_is_refused(tmp_path):
    p = write_las(tmp_path / "m.las", _pts(4), point_format=3)
    data = bytearray(p.read_bytes())
    struct.pack_into("<I", data, 107, N - 7)  # legacy count
    struct.pack_into("<Q", data, 247, N - 7)  # LAS 1.4 count
    p.write_bytes(bytes(data))
    with pytest.raises(InputFileError, match=r"declares 493 points, but the file holds 7 more point records"):
        read_las(p)


def test_laz_fixed_chunks_header_under_claiming_is_refused(tmp_path):
    """120,000 points in chunks of 50,000 (three chunks): 60,000 declared fit in two."""
    pts = np.random.default_rng(5).normal(size=(120_000, 3))
    p = write_las(tmp_path / "m.laz", pts, point_format=3)
    data = bytearray(p.read_bytes())
    struct.pack_into("<Q", data, 247, 60_000)
    struct.pack_into("<I", data, 107, 60_000)
    p.write_bytes(bytes(data))
    with pytest.raises(
        InputFileError, match=r"60000 points declared, but its 3 chunks of 50000 points hold more than 100000"
    ):
        read_las(p)


def variable_chunk_laz(path, pts, chunk=150):
    """A LAZ file (point format 3) compressed in variable-size chunks of ``chunk`` points, by lazrs."""
    lazrs = pytest.importorskip("lazrs")
    raw = write_las(path.with_suffix(".las"), pts, point_format=3).read_bytes()
    off, nvlr = struct.unpack_from("<II", raw, 96)
    rec = struct.unpack_from("<H", raw, 105)[0]
    vlr = lazrs.LazVlr.new_for_compression(3, rec - 34, True)
    data = bytes(vlr.record_data())
    vlr_bytes = struct.pack("<H16sHH32s", 0, b"laszip encoded", 22204, len(data), b"") + data
    head = bytearray(raw[:off])
    struct.pack_into("<II", head, 96, off + len(vlr_bytes), nvlr + 1)
    head[104] |= 0x80  # the compressed bit of the point format
    buf = io.BytesIO()
    buf.write(bytes(head) + vlr_bytes)
    c = lazrs.LasZipCompressor(buf, vlr)
    c.reserve_offset_to_chunk_table()
    body = raw[off:]
    for i in range(0, len(pts), chunk):
        c.compress_many(body[i * rec : (i + chunk) * rec])
        c.finish_current_chunk()
    c.done()
    path.write_bytes(buf.getvalue())
    return path


def test_laz_variable_chunks_read_and_huge_count_refused(tmp_path):
    pts = _pts(6)
    p = variable_chunk_laz(tmp_path / "v.laz", pts)
    cf = read_las(p)
    assert cf.points.shape == (N, 3) and np.abs(cf.points - pts).max() <= 0.0005 + 1e-9
    for n in (2**32, N + 1, N - 1):
        data = bytearray(p.read_bytes())
        struct.pack_into("<Q", data, 247, n)
        struct.pack_into("<I", data, 107, 0 if n >= 2**32 else n)
        bad = tmp_path / f"v{n}.laz"
        bad.write_bytes(bytes(data))
        with pytest.raises(InputFileError) as e:
            read_las(bad)
        assert f"{n} points declared, but its chunk table lists {N} points" in str(e.value)
        assert str(bad) in str(e.value)


def test_pts_first_line_under_claiming_is_refused(tmp_path):
    pts = _pts(7)
    p = tmp_path / "m.pts"
    p.write_text(f"{N - 50}\n" + "".join(f"{x:.5f} {y:.5f} {z:.5f}\n" for x, y, z in pts))
    _refused(p, f"under-claimed .pts: its first line declares {N - 50} points, the file holds {N} rows")
