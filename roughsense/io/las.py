"""LAS / LAZ survey clouds (ASPRS LAS 1.0-1.4; LAZ through laspy's ``lazrs`` backend) as float64
x, y, z [m], whole or a range of points at a time.

    >>> info = las_info("site.laz")                  # header only: count, scales, offsets, bounds
    >>> for pts in iter_las_chunks("site.laz", 1_000_000):   # (n, 3) float64, file order
    ...     ...
    >>> pts = read_las_range("site.laz", 2_000_000, 3_000_000)  # seek: one chunk of a task
    >>> read_las("site.laz").points                  # the whole cloud (a CloudFile)

The coordinates are laspy's scaled values, ``X * scale + offset`` in float64, the same whichever
way the points are read (whole, in chunks, or from a seek), so a tiled map built from ranges is
the map of the whole cloud. LAZ files are decompressed with only the x, y, z fields selected
(the other fields are not decoded). A file that is missing, empty, not LAS, cut short or whose
compressed data are damaged is an :class:`~roughsense.errors.InputFileError` naming it.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roughsense.errors import InputFileError, PointCloudError
from roughsense.io.error_text import error_text

LAS_SUFFIXES = (".las", ".laz")


@dataclass(frozen=True)
class LasInfo:
    """What a LAS / LAZ header says: points, format, scales and offsets [m], bounds [m]
    ``(xmin, ymin, zmin, xmax, ymax, zmax)``, compressed or not, and the CRS as WKT if any."""

    path: Path
    n_points: int
    version: str
    point_format: int
    scales: tuple[float, float, float]
    offsets: tuple[float, float, float]
    bounds: tuple[float, float, float, float, float, float]
    compressed: bool
    crs_wkt: str | None = None


def _laspy():
    try:
        import laspy
    except ImportError as e:  # a broken installation, not the user's file
        raise InputFileError(f"LAS / LAZ files need the laspy package ({e})") from None
    return laspy


def _check_path(p: Path) -> None:
    if not p.exists():
        raise InputFileError(f"point-cloud file {p} does not exist")
    if p.is_dir():
        raise InputFileError(f"{p} is a folder, expected a .las or .laz file")
    if p.suffix.lower() not in LAS_SUFFIXES:
        raise InputFileError(f"{p}: not a LAS / LAZ file (expected {' or '.join(LAS_SUFFIXES)})")
    if p.stat().st_size == 0:
        raise InputFileError(f"point-cloud file {p} is empty (0 bytes)")


def _open(p: Path):
    """An open laspy reader with the LAZ backend chosen (single-threaded lazrs: one task a core)
    and only x, y, z decompressed."""
    laspy = _laspy()
    _check_path(p)
    kw: dict = {}
    if p.suffix.lower() == ".laz":
        backends = laspy.LazBackend.detect_available()
        if not backends:
            raise InputFileError(f"{p}: reading LAZ needs a LAZ backend for laspy (pip install lazrs)")
        kw["laz_backend"] = laspy.LazBackend.Lazrs if laspy.LazBackend.Lazrs in backends else backends[0]
        sel = laspy.DecompressionSelection
        kw["decompression_selection"] = sel.XY_RETURNS_CHANNEL | sel.Z
    _check_vlr_counts(p)
    try:
        r = laspy.open(p, **kw)
    except BaseException as e:  # laspy raises LaspyException, ValueError, struct errors on foreign files
        if not _reader_error(e):
            raise
        raise InputFileError(f"{p} is not a readable LAS / LAZ file: {error_text(e)}") from None
    if p.suffix.lower() == ".laz":
        try:
            _check_laz(p, r.header)
        except BaseException:
            r.close()
            raise
    return r


def _quiet():
    """What lazrs prints while it decompresses kept off the terminal: a panic on damaged data
    prints its message (and, under RUST_BACKTRACE, a 40-frame backtrace) to file descriptor 2
    before it becomes the exception that is reported in one line. In the main thread only: the
    descriptors are the process's, and a worker thread (a Dask task) must not swallow what the
    other threads print meanwhile."""
    import contextlib
    import threading

    from roughsense.io.captured import captured_output

    if threading.current_thread() is not threading.main_thread():
        return contextlib.nullcontext()
    return captured_output()


def _check_vlr_counts(p: Path) -> None:
    """The record counts of the LAS header checked against the file before laspy reads them:
    laspy reads every variable-length record the header counts, so a flipped bit in the count
    (2**25 records in a 2 KB file) took minutes and GBs. Each VLR takes at least its 54-byte
    header before the point data; each extended VLR (LAS 1.4) 60 bytes from its start on."""
    import struct

    with open(p, "rb") as fh:
        head = fh.read(375)
    if len(head) < 227 or head[:4] != b"LASF":
        return  # not LAS (or cut inside the header): laspy's own error says so
    header_size, data_offset, n_vlrs = struct.unpack_from("<HII", head, 94)
    room = min(data_offset, p.stat().st_size) - header_size  # an offset past the end holds nothing more
    if n_vlrs * 54 > max(room, 0):
        raise InputFileError(
            f"{p}: damaged LAS header: it counts {n_vlrs} variable-length records, but the "
            f"{max(room, 0)} bytes between its header and its points hold at most {max(room, 0) // 54}"
        )
    minor = head[25]
    if minor >= 4 and len(head) >= 247:
        evlr_start, n_evlrs = struct.unpack_from("<QI", head, 235)
        size = p.stat().st_size
        if n_evlrs and (evlr_start > size or n_evlrs * 60 > size - evlr_start):
            raise InputFileError(
                f"{p}: damaged LAS header: it counts {n_evlrs} extended variable-length records from "
                f"byte {evlr_start}, the file has {size} bytes"
            )


def _reader_error(e: BaseException) -> bool:
    """Whether ``e`` is a reader library's error on a damaged file: an Exception, or the panic
    of a Rust extension (lazrs), which pyo3 raises as a BaseException (``PanicException``)."""
    return isinstance(e, Exception) or type(e).__name__ == "PanicException"


#: the LASzip VLR (user id "laszip encoded", record 22204): chunk size at byte 12 of its data;
#: a chunk size of 2**32 - 1 means variable-sized chunks
_LASZIP_VLR = ("laszip encoded", 22204)
_VARIABLE_CHUNKS = 0xFFFFFFFF


def _check_laz(p: Path, header) -> None:
    """The LAZ chunk table checked before lazrs reads it: lazrs allocates the table from its
    entry count and aborts the process (no Python exception) when that allocation fails, so a
    damaged table offset or count (one flipped bit) must be refused here. The table offset (the
    first 8 bytes of the point data, or the file's last 8 when they are -1) must lie between the
    data and the end; its count must fit the bytes before it (a chunk holds at least one byte)
    and, for fixed-size chunks, the declared points."""
    import struct

    vlr = next(
        (v for v in header.vlrs if (getattr(v, "user_id", ""), getattr(v, "record_id", 0)) == _LASZIP_VLR),
        None,
    )
    data = bytes(getattr(vlr, "record_data", b"") or b"") if vlr is not None else b""
    if len(data) < 34:
        raise InputFileError(
            f"{p}: damaged LAZ file: its LASzip VLR is {'missing' if vlr is None else f'{len(data)} bytes'} "
            "(expected at least 34 bytes)"
        )
    chunk_size = struct.unpack_from("<I", data, 12)[0]
    start = int(header.offset_to_point_data)
    size = p.stat().st_size
    n = int(header.point_count)
    with open(p, "rb") as fh:
        fh.seek(start)
        raw = fh.read(8)
        if len(raw) < 8:
            raise InputFileError(f"{p}: truncated LAZ file: no chunk-table offset after the header")
        table = struct.unpack("<q", raw)[0]
        if table == -1:  # written as a stream: the offset is in the file's last 8 bytes
            fh.seek(max(size - 8, 0))
            table = struct.unpack("<q", fh.read(8).rjust(8, b"\0"))[0]
        if not start + 8 <= table <= size - 8:
            raise InputFileError(
                f"{p}: damaged or truncated LAZ file: its chunk table is at byte {table}, expected "
                f"between {start + 8} and {size - 8} (the file has {size} bytes)"
            )
        fh.seek(table)
        _, chunks = struct.unpack("<II", fh.read(8))
    most = table - (start + 8)
    if chunk_size not in (0, _VARIABLE_CHUNKS):
        most = min(most, -(-n // chunk_size) + 1)
    if chunks > most or (n > 0 and chunks == 0):
        raise InputFileError(
            f"{p}: damaged LAZ file: its chunk table lists {chunks} chunks, expected 1 to {most} "
            f"({n} points declared, chunks of {chunk_size if chunk_size != _VARIABLE_CHUNKS else 'variable'} points)"
        )
    if chunk_size not in (0, _VARIABLE_CHUNKS) and n > chunks * chunk_size:
        raise InputFileError(
            f"{p}: damaged LAZ file: {n} points declared, but its {chunks} chunks of {chunk_size} points "
            f"hold at most {chunks * chunk_size}"
        )
    if chunk_size not in (0, _VARIABLE_CHUNKS) and n <= (chunks - 1) * chunk_size:
        raise InputFileError(
            f"{p}: damaged LAZ file: {n} points declared, but its {chunks} chunks of {chunk_size} points "
            f"hold more than {(chunks - 1) * chunk_size} (a header that under-claims its points)"
        )
    entries = _chunk_table(p, data, start)
    if chunk_size == _VARIABLE_CHUNKS:  # the table holds each chunk's point count: they add up to n
        held = sum(int(k) for k, _ in entries)
        if held != n:
            raise InputFileError(
                f"{p}: damaged LAZ file: {n} points declared, but its chunk table lists {held} points "
                f"in {len(entries)} chunks"
            )
    _check_laz_layers(p, data, start, table, entries)


def _chunk_table(p: Path, vlr_data: bytes, start: int) -> list[tuple[int, int]]:
    """The LAZ chunk table, (points, bytes) per chunk (read by lazrs, once its offset and count
    were checked: no allocation beyond the file's size)."""
    lazrs = __import__("lazrs")
    with open(p, "rb") as fh:
        fh.seek(start)
        try:
            return [(int(k), int(b)) for k, b in lazrs.read_chunk_table(fh, lazrs.LazVlr(vlr_data))]
        except BaseException as e:
            if not _reader_error(e):
                raise
            raise InputFileError(f"{p}: damaged LAZ file: its chunk table: {error_text(e)}") from None


#: layers per LASzip item type of the layered (LAS 1.4 point formats 6-10) compressor; BYTE14
#: (14) has one layer per extra byte
_LAYERS = {10: 9, 11: 1, 12: 2, 13: 1}


def _check_laz_layers(
    p: Path, vlr_data: bytes, start: int, table: int, entries: list[tuple[int, int]]
) -> None:
    """The layer sizes at the start of each chunk of a layered LAZ (point formats 6-10) checked
    against the chunk's size: lazrs allocates every layer at its stored size (up to 4 GB each, a
    process abort when that fails) before it reads it."""
    import struct

    (n_items,) = struct.unpack_from("<H", vlr_data, 32)
    items = [
        struct.unpack_from("<HHH", vlr_data, 34 + 6 * i)
        for i in range(n_items)
        if 40 + 6 * i <= len(vlr_data)
    ]
    if not items or any(t not in _LAYERS and t != 14 for t, _, _ in items):
        return  # the older, non-layered compressor: no sizes stored ahead of the data
    first = sum(size for _, size, _ in items)  # the chunk's first point, stored raw
    n_layers = sum(size if t == 14 else _LAYERS[t] for t, size, _ in items)
    with open(p, "rb") as fh:
        pos = start + 8
        for k, (_, nbytes) in enumerate(entries):
            fh.seek(pos + first + 4)
            raw = fh.read(4 * n_layers)
            if len(raw) == 4 * n_layers:
                sizes = struct.unpack(f"<{n_layers}I", raw)
                if sum(sizes) > max(nbytes, table - pos):
                    raise InputFileError(
                        f"{p}: damaged LAZ file: chunk {k} stores layers of {sum(sizes)} bytes in "
                        f"{nbytes} bytes"
                    )
            pos += int(nbytes)


def las_info(path: str | os.PathLike) -> LasInfo:
    """The header of a LAS / LAZ file (reads no points)."""
    p = Path(path)
    with _open(p) as r:
        h = r.header
        try:
            crs = h.parse_crs()
            wkt = crs.to_wkt() if crs is not None else None
        except Exception:  # noqa: BLE001 - a CRS needs pyproj; a missing or odd one is not an error here
            wkt = None
        info = LasInfo(
            p,
            int(h.point_count),
            f"{h.version.major}.{h.version.minor}",
            int(h.point_format.id),
            tuple(float(v) for v in h.scales),  # type: ignore[arg-type]
            tuple(float(v) for v in h.offsets),  # type: ignore[arg-type]
            tuple(float(v) for v in (*h.mins, *h.maxs)),  # type: ignore[arg-type]
            p.suffix.lower() == ".laz",
            wkt,
        )
    _check_size(info)
    return info


def _check_size(info: LasInfo) -> None:
    """An uncompressed file must hold the records its header declares (a cut file otherwise)."""
    if info.compressed or info.n_points == 0:
        return
    laspy = _laspy()
    with open(info.path, "rb") as fh:
        try:
            h = laspy.LasHeader.read_from(fh)
        except Exception as e:  # noqa: BLE001 - already read once by laspy.open: a race with a writer
            raise InputFileError(
                f"{info.path}: its LAS header could not be read: {error_text(e, kind=False)}"
            ) from None
    size = int(h.point_format.size)
    need = int(h.offset_to_point_data) + info.n_points * size
    have = info.path.stat().st_size
    if have < need:
        raise InputFileError(
            f"{info.path}: truncated LAS file: the header declares {info.n_points} points "
            f"({need} bytes with the header), the file has {have} bytes"
        )
    # the point records end where the extended VLRs (LAS 1.4) or the waveform packets (1.3) begin
    ends = [
        int(getattr(h, a, 0) or 0) for a in ("start_of_first_evlr", "start_of_waveform_data_packet_record")
    ]
    end = min([e for e in ends if need <= e < have] or [have])
    if end - need >= size:
        raise InputFileError(
            f"{info.path}: its header declares {info.n_points} points, but the file holds "
            f"{(end - need) // size} more point records after them: a header that under-claims its "
            "points, or data appended to the file; refused"
        )


def _xyz(points) -> np.ndarray:
    """float64 (n, 3) of a laspy ScaleAwarePointRecord (scaled x, y, z)."""
    out = np.empty((len(points), 3))
    out[:, 0] = points.x
    out[:, 1] = points.y
    out[:, 2] = points.z
    return out


def read_las_range(path: str | os.PathLike, start: int, stop: int) -> np.ndarray:
    """Points ``[start, stop)`` of the file (file order) as float64 (n, 3) [m]: a seek, then one
    read of ``stop - start`` points (for a LAZ file, decompression from the chunk holding ``start``)."""
    p = Path(path)
    with _open(p) as r:
        n = int(r.header.point_count)
        start, stop = max(0, int(start)), min(n, int(stop))
        if stop <= start:
            return np.empty((0, 3))
        try:
            with _quiet():
                if start:
                    r.seek(start)
                pts = r.read_points(stop - start)
            out = _xyz(pts)
        except InputFileError:
            raise
        except BaseException as e:  # lazrs / numpy errors (and lazrs panics) on damaged or cut data
            if not _reader_error(e):
                raise
            raise _damaged(p, f"points {start}..{stop}", e) from None
    if out.shape[0] != stop - start:
        raise InputFileError(
            f"{p}: truncated: the header declares {n} points, only {start + out.shape[0]} could be read"
        )
    return out


def _damaged(p: Path, what: str, e: BaseException) -> InputFileError:
    """The one-line error of a reader failure (lazrs / numpy, lazrs panics) on damaged or cut data."""
    return InputFileError(f"{p}: {what} could not be read (a damaged or truncated file?): {error_text(e)}")


def iter_las_chunks(path: str | os.PathLike, chunk_points: int = 1_000_000) -> Iterator[np.ndarray]:
    """The points in file order, ``chunk_points`` at a time, as float64 (n, 3) arrays [m]."""
    p = Path(path)
    if chunk_points < 1:
        raise ValueError(f"chunk_points = {chunk_points}: expected >= 1")
    with _open(p) as r:
        n = int(r.header.point_count)
        done = 0
        try:
            chunks = r.chunk_iterator(int(chunk_points))
            while True:
                with _quiet():  # not around the yield: the caller may print meanwhile
                    pts = next(chunks, None)
                if pts is None or len(pts) == 0:
                    break
                done += len(pts)
                yield _xyz(pts)
        except InputFileError:
            raise
        except BaseException as e:  # lazrs / numpy errors (and lazrs panics) on damaged or cut data
            if not _reader_error(e):
                raise
            raise _damaged(p, f"points from {done} on", e) from None
    if done != n:
        raise InputFileError(f"{p}: truncated: the header declares {n} points, only {done} could be read")


def read_las(path: str | os.PathLike, chunk_points: int = 4_000_000):
    """The whole cloud as a :class:`~roughsense.io.clouds.CloudFile` (finite points float64,
    ``reader="laspy"``); the values are those of :func:`iter_las_chunks`."""
    from roughsense.io.clouds import CloudFile

    p = Path(path)
    info = las_info(p)
    if info.n_points == 0:
        raise PointCloudError(f"point cloud {p} has no points (its header declares 0)")
    # the chunks as read, joined: memory follows the points the file holds, not its header's
    # count (a damaged count of 2**33 points must not allocate 192 GB before the read fails)
    parts = list(iter_las_chunks(p, chunk_points))
    pts = np.concatenate(parts) if len(parts) > 1 else parts[0] if parts else np.empty((0, 3))
    ok = np.isfinite(pts).all(axis=1)  # scaled integers are finite unless a scale is not
    dropped = int((~ok).sum())
    if dropped:
        pts = pts[ok]
    if pts.shape[0] == 0:
        raise PointCloudError(f"point cloud {p} has no finite points ({dropped} NaN/inf dropped)")
    return CloudFile(p, np.ascontiguousarray(pts), int(ok.size), dropped, "laspy")


def write_las(
    path: str | os.PathLike,
    points: np.ndarray,
    scale: float = 0.001,
    offset: tuple[float, float, float] | None = None,
    point_format: int = 6,
) -> Path:
    """Write x, y, z [m] as LAS 1.4 (``.las``) or LAZ (``.laz``, compressed by lazrs), atomically.
    Coordinates are stored as integers of ``scale`` metres around ``offset`` (default: the
    minimum, rounded to the scale)."""
    laspy = _laspy()
    from roughsense.io.atomic import atomic_path

    p = Path(path)
    if p.suffix.lower() not in LAS_SUFFIXES:
        raise InputFileError(f"{p}: expected a .las or .laz path")
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise PointCloudError(f"points must have shape (n, 3), got {pts.shape}")
    h = laspy.LasHeader(point_format=point_format, version="1.4")
    h.scales = np.array([scale] * 3)
    off = pts.min(axis=0) if offset is None and len(pts) else np.asarray(offset or (0.0, 0.0, 0.0))
    h.offsets = np.round(np.asarray(off, float) / scale) * scale
    las = laspy.LasData(h)
    las.x, las.y, las.z = pts[:, 0], pts[:, 1], pts[:, 2]
    with atomic_path(p) as tmp:
        las.write(str(tmp), do_compress=p.suffix.lower() == ".laz")
    return p


__all__ = [
    "LAS_SUFFIXES",
    "LasInfo",
    "las_info",
    "read_las",
    "read_las_range",
    "iter_las_chunks",
    "write_las",
]
