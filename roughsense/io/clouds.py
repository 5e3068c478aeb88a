"""Point-cloud files -> float64 (n, 3) arrays [m]: binary PLY / PCD by a zero-copy NumPy reader,
every other encoding (ASCII PLY / PCD, compressed PCD, XYZ, PTS, ...) by Open3D, ``.npy`` by NumPy.

No corrupt file yields points: the header of a PLY / PCD is checked against the file size before
anything is read (:mod:`roughsense.io.cloud_reader`), an ASCII body against its header, and
Open3D's own reports of what it could not read (it pads those points with zeros or leaves them
uninitialised and carries on) are caught, as is a point count that differs from the header's.
Non-finite points are dropped and counted (with a warning). Errors name the file and what was
expected: a missing file, an unsupported extension, a truncated or over-claimed file, a file that
cannot be parsed as a point cloud, or a cloud with no points. Reading a binary PLY / PCD or a
``.npy`` imports neither Open3D nor numba.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roughsense.errors import InputFileError, PointCloudError
from roughsense.io.captured import captured_output
from roughsense.io.error_text import error_text

OPEN3D_SUFFIXES = (".ply", ".pcd", ".xyz", ".xyzn", ".xyzrgb", ".pts")
NUMPY_SUFFIXES = (".npy",)
SUPPORTED = OPEN3D_SUFFIXES + NUMPY_SUFFIXES


@dataclass(frozen=True)
class CloudFile:
    """A loaded cloud: finite points [m] float64 (n, 3), and what was dropped. ``reader``: which
    reader read it (``"binary"``: the NumPy reader of binary PLY / PCD; ``"open3d"``; ``"npy"``)."""

    path: Path
    points: np.ndarray
    n_read: int
    n_dropped: int
    reader: str = "open3d"


def read_cloud(path: str | os.PathLike) -> CloudFile:
    """Read a point-cloud file; raise InputFileError / PointCloudError with the reason."""
    p = Path(path)
    if not p.exists():
        raise InputFileError(f"point-cloud file {p} does not exist")
    if p.is_dir():
        raise InputFileError(f"{p} is a folder, expected a point-cloud file ({', '.join(SUPPORTED)})")
    suffix = p.suffix.lower()
    if suffix not in SUPPORTED:
        raise InputFileError(
            f"{p}: unsupported point-cloud extension '{p.suffix}' (supported: {', '.join(SUPPORTED)})"
        )
    if p.stat().st_size == 0:
        raise InputFileError(f"point-cloud file {p} is empty (0 bytes)")
    if suffix in NUMPY_SUFFIXES:
        pts, reader = _read_npy(p), "npy"
    elif suffix in (".ply", ".pcd"):
        pts, reader = _read_ply_pcd(p)
    else:
        pts, reader = _read_open3d(p), "open3d"
        _check_text_rows(p, pts.shape[0])
    return _finite(p, pts, reader)


def _read_npy(p: Path) -> np.ndarray:
    try:
        # a memory map: the header is checked against the file size before anything is read
        arr = np.load(p, allow_pickle=False, mmap_mode="r")
    except Exception as e:
        raise InputFileError(f"{p} is not a readable .npy array: {error_text(e, kind=False)}") from None
    if not isinstance(arr, np.ndarray) or arr.dtype.fields is not None or arr.dtype.kind not in "iuf":
        raise InputFileError(
            f"{p}: expected a numeric (n, 3) array of x, y, z, got dtype {getattr(arr, 'dtype', type(arr))}"
        )
    if arr.ndim != 2 or arr.shape[1] < 3:
        raise PointCloudError(f"{p}: expected an (n, 3) array of x, y, z, got shape {arr.shape}")
    try:
        return np.array(arr[:, :3], dtype=np.float64)
    except (OSError, ValueError) as e:  # the file changed under the map
        raise InputFileError(f"{p} could not be read: {error_text(e, kind=False)}") from None


def _read_ply_pcd(p: Path) -> tuple[np.ndarray, str]:
    from roughsense.io.cloud_reader import check_ascii, read_binary_points, read_header

    h = read_header(p)
    if h.n_points == 0:
        raise PointCloudError(f"point cloud {p} has no points (its header declares 0)")
    binary = h.fast
    # checked before any point is read: bytes past the declared points (binary), rows (ASCII)
    extra = h.trailing if binary else check_ascii(h) if h.encoding == "ascii" else 0
    record = h.record.itemsize if h.record is not None else 1
    if (binary and extra >= record) or (not binary and extra > 0):
        # a whole point's worth (or a row) past the declared data: a header that under-claims
        # (the map would silently hold part of the cloud) or data appended to the file
        what = f"{extra} bytes ({extra // record} points' worth)" if binary else f"{extra} rows"
        raise InputFileError(
            f"{p}: its header declares {h.n_points} points, but the file holds {what} more after "
            "them: a header that under-claims, or data appended to the file; refused"
        )
    if binary:
        pts, reader = read_binary_points(h), "binary"
    else:
        pts, reader = _read_open3d(p, h.n_points), "open3d"
    if extra:
        unit = "bytes" if reader == "binary" else "rows"
        warnings.warn(
            f"{p}: {extra} {unit} past the {h.n_points} points its header declares were ignored",
            stacklevel=4,
        )
    return pts, reader


def _read_open3d(p: Path, expected: int | None = None) -> np.ndarray:
    """Open3D's reader, with what it prints captured: any warning or RPly error (it pads the
    points it could not read and carries on) and any count other than ``expected`` refuse the file."""
    try:
        import open3d as o3d
    except KeyboardInterrupt:
        raise
    except Exception as e:  # a broken installation, not the user's file
        raise InputFileError(f"cannot read {p}: Open3D failed to import ({e})") from None

    prev = o3d.utility.get_verbosity_level()
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Warning)
    try:
        with captured_output() as said:
            pcd = o3d.io.read_point_cloud(p, remove_nan_points=False, remove_infinite_points=False)
            pts = np.array(pcd.points, dtype=np.float64)
    except MemoryError:
        raise InputFileError(
            f"{p}: not enough memory to read it (does its header over-claim the points?)"
        ) from None
    finally:
        o3d.utility.set_verbosity_level(prev)
    problem = _open3d_problem(said[0])
    if problem:
        raise InputFileError(f"{p} could not be read as a point cloud: {problem}")
    if pts.shape[0] == 0:
        if _declares_zero_points(p):
            raise PointCloudError(f"point cloud {p} has no points")
        raise InputFileError(
            f"{p} could not be read as a point cloud (Open3D found no points; is it a valid {p.suffix} file?)"
        )
    if expected is not None and pts.shape[0] != expected:
        raise InputFileError(
            f"{p}: the header declares {expected} points, Open3D read {pts.shape[0]}: a damaged file"
        )
    return pts


def _open3d_problem(text: str) -> str:
    """The first line of what Open3D / RPly printed that reports a failure ("" if none)."""
    import re

    text = re.sub(r"\x1b\[[0-9;]*m", "", text)
    for line in text.splitlines():
        s = line.strip()
        if s and ("RPly" in s or "fail" in s.lower() or "error" in s.lower() or "WARNING" in s):
            return s.replace("[Open3D WARNING] ", "").replace("[Open3D ERROR] ", "").strip(" .")
    return ""


def _check_text_rows(p: Path, n_read: int) -> None:
    """XYZ / PTS (read by Open3D line by line): it skips lines it cannot parse (XYZ) or leaves
    points it could not read uninitialised (PTS, whose first line is the count); refuse both."""
    with open(p, "rb") as fh:
        first = fh.readline()
        lines = [first, *fh] if p.suffix.lower() != ".pts" else list(fh)
    rows = sum(1 for line in lines if line.strip() and not line.lstrip().startswith(b"#"))
    if p.suffix.lower() == ".pts":
        try:
            declared = int(first.split()[0])
        except (ValueError, IndexError):
            raise InputFileError(f"{p}: the first line of a .pts file must be the number of points") from None
        if rows != declared or n_read != declared:  # fewer rows: cut or over-claimed; more: under-claimed
            what = "truncated or over-claimed" if rows < declared or n_read != declared else "under-claimed"
            raise InputFileError(
                f"{p}: {what} .pts: its first line declares {declared} points, the file "
                f"holds {rows} rows (Open3D read {n_read})"
            )
    elif n_read != rows:
        raise InputFileError(
            f"{p}: {rows - n_read} of {rows} lines could not be read as x y z numbers (a damaged or mixed file?)"
        )


def _declares_zero_points(p: Path) -> bool:
    try:
        head = p.read_bytes()[:4096].decode("ascii", "ignore").lower()
    except OSError:
        return False
    return ("element vertex 0\n" in head) or ("\npoints 0\n" in head)


def _finite(p: Path, pts: np.ndarray, reader: str) -> CloudFile:
    # one sum first: NaN and inf propagate (inf - inf = NaN), so a finite sum means every point is
    # finite; an overflow to inf only sends the check to the exact, per-point path
    if pts.shape[0] and np.isfinite(pts.sum()):
        return CloudFile(p, np.ascontiguousarray(pts), int(pts.shape[0]), 0, reader)
    ok = np.isfinite(pts).all(axis=1)
    dropped = int((~ok).sum())
    if dropped:
        warnings.warn(f"{p}: dropped {dropped} of {len(pts)} points with NaN/inf coordinates", stacklevel=3)
        pts = pts[ok]
    if pts.shape[0] == 0:
        raise PointCloudError(f"point cloud {p} has no finite points ({dropped} NaN/inf dropped)")
    return CloudFile(p, np.ascontiguousarray(pts), int(ok.size), dropped, reader)


def write_cloud(path: str | os.PathLike, points: np.ndarray, colors: np.ndarray | None = None) -> Path:
    """Write points (and optional RGB in [0, 1]) with Open3D, atomically; float64 is kept."""
    import open3d as o3d

    from roughsense.io.atomic import atomic_path

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    if colors is not None:
        pcd.colors = o3d.utility.Vector3dVector(np.asarray(colors, dtype=np.float64))
    p = Path(path)
    with atomic_path(p) as tmp:
        if not o3d.io.write_point_cloud(tmp, pcd):
            raise InputFileError(f"Open3D could not write {p}")
    return p
