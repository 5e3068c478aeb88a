"""Point clouds read a range of points at a time, for maps larger than memory.

    >>> src = chunked_cloud("site.laz")        # header only
    >>> src.n_points, src.reader
    >>> for a, b in src.ranges(1_000_000):     # what one task reads
    ...     pts, dropped = src.read(a, b)       # float64 (n, 3) [m], finite points, file order

Binary PLY / PCD are a read-only memory map of their point records (the header checked against
the file size by :func:`roughsense.io.cloud_reader.read_header`): a range is one strided copy
of x, y, z to float64, the values :func:`roughsense.io.clouds.read_cloud` gives (a conversion
to float64 is exact for every scalar type). ``.npy`` is a memory map too. LAS / LAZ go through
:mod:`roughsense.io.las` (a seek, then a read). Every other encoding (ASCII PLY / PCD,
``binary_compressed`` PCD, XYZ, PTS) cannot be read by range: :func:`chunked_cloud` reads such
a file whole with ``read_cloud`` (``reader = "whole"``), which is only right for clouds that fit
in memory (``whole=False`` makes it an error instead).

Non-finite points are dropped from each range and counted, as ``read_cloud`` drops them from the
whole cloud, so the points of the ranges, in order, are the points of ``read_cloud``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from roughsense.errors import InputFileError, PointCloudError
from roughsense.io.error_text import error_text
from roughsense.io.las import LAS_SUFFIXES, las_info, read_las_range

#: suffixes read by range (LAS / LAZ, binary PLY / PCD, .npy)
CHUNKED_SUFFIXES = (".ply", ".pcd", ".npy") + LAS_SUFFIXES


@dataclass
class ChunkedCloud:
    """A point-cloud file opened for reading by ranges of points (see the module doc).

    ``reader``: ``"binary"`` (PLY / PCD records), ``"npy"``, ``"laspy"`` or ``"whole"`` (read
    at once; ``points`` then holds the finite cloud). Picklable: a task gets the path and the
    layout, not the data (except ``"whole"``)."""

    path: Path
    n_points: int
    reader: str
    record: np.dtype | None = None
    offset: int = 0
    xyz: tuple[str, str, str] | None = None
    points: np.ndarray | None = field(default=None, repr=False)
    n_dropped_whole: int = 0

    def ranges(self, chunk_points: int) -> list[tuple[int, int]]:
        """``[(start, stop), ...]`` covering every point in file order, ``chunk_points`` each."""
        if chunk_points < 1:
            raise ValueError(f"chunk_points = {chunk_points}: expected >= 1")
        n = self.n_points
        return [(a, min(n, a + chunk_points)) for a in range(0, n, chunk_points)]

    def read(self, start: int, stop: int) -> tuple[np.ndarray, int]:
        """The finite points of records ``[start, stop)`` as float64 (n, 3) [m] and how many
        non-finite ones were dropped."""
        start, stop = max(0, int(start)), min(self.n_points, int(stop))
        if stop <= start:
            return np.empty((0, 3)), 0
        if self.reader == "whole":
            assert self.points is not None
            # the finite cloud: the dropped points are counted once, with the first range
            return self.points[start:stop].copy(), (self.n_dropped_whole if start == 0 else 0)
        if self.reader == "laspy":
            pts = read_las_range(self.path, start, stop)
        elif self.reader == "npy":
            pts = self._read_npy(start, stop)
        else:
            pts = self._read_records(start, stop)
        return _finite(pts)

    def _read_records(self, start: int, stop: int) -> np.ndarray:
        assert self.record is not None and self.xyz is not None
        try:
            mm = np.memmap(self.path, dtype=self.record, mode="r", offset=self.offset, shape=(self.n_points,))
        except (OSError, ValueError) as e:  # the file changed since its header was checked
            raise InputFileError(f"{self.path} could not be read: {error_text(e, kind=False)}") from None
        try:
            view = mm[start:stop]
            out = np.empty((stop - start, 3))
            for k, name in enumerate(self.xyz):
                col = view[name]
                out[:, k] = col if col.ndim == 1 else col[:, 0]
            return out
        finally:
            del mm

    def _read_npy(self, start: int, stop: int) -> np.ndarray:
        try:
            arr = np.load(self.path, allow_pickle=False, mmap_mode="r")
            return np.array(arr[start:stop, :3], dtype=np.float64)
        except (OSError, ValueError) as e:
            raise InputFileError(f"{self.path} could not be read: {error_text(e, kind=False)}") from None


def _finite(pts: np.ndarray) -> tuple[np.ndarray, int]:
    if pts.shape[0] == 0 or np.isfinite(pts.sum()):
        return pts, 0
    ok = np.isfinite(pts).all(axis=1)
    return np.ascontiguousarray(pts[ok]), int((~ok).sum())


def chunked_cloud(path: str | os.PathLike, whole: bool = True) -> ChunkedCloud:
    """Open a cloud file for reading by ranges (checks the header, reads no points); a file whose
    encoding cannot be read by range is read whole if ``whole``, else an InputFileError."""
    p = Path(path)
    if not p.exists():
        raise InputFileError(f"point-cloud file {p} does not exist")
    if p.is_dir():
        raise InputFileError(f"{p} is a folder, expected a point-cloud file")
    suffix = p.suffix.lower()
    if suffix in LAS_SUFFIXES:
        info = las_info(p)
        if info.n_points == 0:
            raise PointCloudError(f"point cloud {p} has no points (its header declares 0)")
        return ChunkedCloud(p, info.n_points, "laspy")
    if p.stat().st_size == 0:
        raise InputFileError(f"point-cloud file {p} is empty (0 bytes)")
    if suffix in (".ply", ".pcd"):
        from roughsense.io.cloud_reader import read_header

        h = read_header(p)
        if h.n_points == 0:
            raise PointCloudError(f"point cloud {p} has no points (its header declares 0)")
        if h.fast and h.record is not None and h.points_offset is not None and h.xyz is not None:
            return ChunkedCloud(p, h.n_points, "binary", h.record, int(h.points_offset), h.xyz)
    elif suffix == ".npy":
        try:
            arr = np.load(p, allow_pickle=False, mmap_mode="r")
        except Exception as e:
            raise InputFileError(f"{p} is not a readable .npy array: {error_text(e, kind=False)}") from None
        if arr.dtype.fields is not None or arr.dtype.kind not in "biuf" or arr.ndim != 2 or arr.shape[1] < 3:
            raise InputFileError(
                f"{p}: expected a numeric (n, 3) array of x, y, z, got {arr.dtype} {arr.shape}"
            )
        return ChunkedCloud(p, int(arr.shape[0]), "npy")
    if not whole:
        raise InputFileError(
            f"{p}: this encoding cannot be read in chunks (expected binary PLY / PCD, .npy, LAS or LAZ; "
            "convert it, e.g. to binary PLY)"
        )
    from roughsense.io.clouds import read_cloud

    cf = read_cloud(p)
    return ChunkedCloud(p, int(cf.points.shape[0]), "whole", points=cf.points, n_dropped_whole=cf.n_dropped)


__all__ = ["CHUNKED_SUFFIXES", "ChunkedCloud", "chunked_cloud"]
