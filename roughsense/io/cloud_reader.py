"""Headers of PLY and PCD point-cloud files, checked against the file, and a zero-copy reader of
their binary encodings (NumPy only: no Open3D, no numba).

:func:`read_header` parses the header the way Open3D's readers (RPly for PLY, ``FilePCD.cpp``)
do and checks it against the file size: a file cut short, a header that claims more points
than the file holds, a garbage header or an impossible layout is an
:class:`~roughsense.errors.InputFileError` naming the file and what was expected — before any
point is allocated. Bytes past the declared data are reported in ``CloudHeader.trailing``.

:func:`read_binary_points` reads x, y, z of a binary PLY (little or big endian, any vertex
property layout, every PLY scalar type; other properties are skipped by the record stride;
fixed-size elements before the vertices are skipped by their size) or of a ``DATA binary`` PCD
(any field layout, ``COUNT`` > 1 included, types I/U/F of 1, 2, 4 and 8 bytes) as a float64
(n, 3) array, with one copy from the page cache (``readinto`` when the records are exactly
x, y, z as little-endian doubles, a memory map and one strided copy per coordinate otherwise).
The values are Open3D's point for point (a conversion to float64 is exact for every type), with
one deliberate difference: Open3D 0.20 reads 8-byte PCD fields (``F 8``, ``I 8``, ``U 8``) as
0.0, we read their values.

Every other encoding (ASCII PLY / PCD, ``binary_compressed`` PCD, a PLY whose vertices follow an
element with list properties) stays with Open3D; :func:`check_ascii` validates an ASCII body
against its header first (rows, values per row, characters), since Open3D pads what it could
not read with points at the origin.
"""

from __future__ import annotations

import contextlib
import mmap
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from roughsense.errors import InputFileError

#: PLY scalar type names (RPly's, both spellings) -> NumPy type code (without byte order)
PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
#: PCD (TYPE, SIZE) -> NumPy type code; PCD binary data are little endian
PCD_TYPES = {
    ("I", 1): "i1",
    ("I", 2): "i2",
    ("I", 4): "i4",
    ("I", 8): "i8",
    ("U", 1): "u1",
    ("U", 2): "u2",
    ("U", 4): "u4",
    ("U", 8): "u8",
    ("F", 4): "f4",
    ("F", 8): "f8",
}
XYZ = ("x", "y", "z")
_HEAD_CHUNK = 1 << 16
_HEAD_MAX = 1 << 24  # a header longer than 16 MB is not a header
MAX_PCD_COUNT = 1 << 16  # values of one PCD field per point (FPFH: 33, VFH: 308 ...)


@dataclass(frozen=True)
class PlyElement:
    """One ``element`` of a PLY header: its name, count and properties ``(name, type code)``
    (``list_types`` holds ``(count type, item type)`` of the list properties, by name)."""

    name: str
    count: int
    properties: tuple[tuple[str, str], ...]
    list_types: dict = field(default_factory=dict)

    @property
    def fixed(self) -> bool:
        return not self.list_types

    def record(self, order: str) -> np.dtype:
        """The structured dtype of one instance (fixed-size elements only)."""
        return np.dtype([(f"{i}:{n}", order + t) for i, (n, t) in enumerate(self.properties)])


@dataclass(frozen=True)
class CloudHeader:
    """What a PLY / PCD header declares, checked against the file.

    ``encoding``: PLY ``binary_little_endian`` / ``binary_big_endian`` / ``ascii``, PCD
    ``binary`` / ``binary_compressed`` / ``ascii``. ``n_points``: declared points (vertices).
    ``data_offset``: first byte after the header. ``points_offset`` and ``record`` (binary
    encodings with a fixed layout up to the points): where the point records start and their
    structured dtype, with x, y, z at ``xyz`` (field names of ``record``); None where only
    Open3D can read the file. ``trailing``: bytes past the declared data (0 when unknown)."""

    path: Path
    kind: str
    encoding: str
    n_points: int
    data_offset: int
    file_size: int
    record: np.dtype | None = None
    xyz: tuple[str, str, str] | None = None
    points_offset: int | None = None
    trailing: int = 0
    values_per_point: int = 0  # ASCII: numbers per point row (PCD: sum of COUNT)
    ply_elements: tuple[PlyElement, ...] = ()

    @property
    def fast(self) -> bool:
        """Whether :func:`read_binary_points` reads this file (else Open3D does)."""
        return self.record is not None


def read_header(path: str | os.PathLike) -> CloudHeader:
    """The checked header of a ``.ply`` or ``.pcd`` file (by its suffix)."""
    p = Path(path)
    size = p.stat().st_size
    head = _head(p, size, b"end_header" if p.suffix.lower() == ".ply" else b"DATA")
    if p.suffix.lower() == ".ply":
        return _ply_header(p, head, size)
    if p.suffix.lower() == ".pcd":
        return _pcd_header(p, head, size)
    raise InputFileError(f"{p}: not a PLY or PCD file")


def _head(p: Path, size: int, marker: bytes) -> bytes:
    """The first bytes of the file, enough to hold the header (up to the line after ``marker``)."""
    with open(p, "rb") as fh:
        head = fh.read(_HEAD_CHUNK)
        while True:
            i = head.find(marker)
            if (i >= 0 and head.find(b"\n", i) >= 0) or len(head) >= min(size, _HEAD_MAX):
                return head
            head += fh.read(3 * len(head))


# ------------------------------------------------------------------------------------------ PLY
def _ply_header(p: Path, head: bytes, size: int) -> CloudHeader:
    if not head.startswith(b"ply"):
        raise InputFileError(f"{p} is not a PLY file (it does not start with 'ply')")
    m = re.search(rb"(^|\n)end_header[ \t]*\r?\n", head)
    if m is None:
        raise InputFileError(
            f"{p}: PLY header without 'end_header' (expected the header lines, then 'end_header', "
            f"within the first {_HEAD_MAX // 2**20} MB)"
        )
    data_offset = m.end()
    try:
        text = head[: m.start()].decode("ascii")
    except UnicodeDecodeError:
        raise InputFileError(f"{p}: the PLY header is not ASCII text (a damaged file?)") from None
    lines = text.replace("\r", "").split("\n")
    if lines[0].strip() != "ply":
        raise InputFileError(f"{p} is not a PLY file (its first line is not 'ply')")
    fmt = None
    elements: list[dict] = []
    for no, line in enumerate(lines[1:], start=2):
        w = line.split()
        if not w or w[0] in ("comment", "obj_info"):
            continue
        if w[0] == "format":
            if (
                len(w) != 3
                or w[1] not in ("ascii", "binary_little_endian", "binary_big_endian")
                or w[2] != "1.0"
            ):
                raise InputFileError(
                    f"{p}: PLY header line {no} '{line.strip()}': expected 'format ascii|"
                    "binary_little_endian|binary_big_endian 1.0'"
                )
            fmt = w[1]
        elif w[0] == "element":
            if len(w) != 3 or not w[2].isdigit():
                raise InputFileError(
                    f"{p}: PLY header line {no} '{line.strip()}': expected 'element NAME COUNT' "
                    "with a non-negative integer count"
                )
            elements.append({"name": w[1], "count": int(w[2]), "props": [], "lists": {}})
        elif w[0] == "property":
            if not elements:
                raise InputFileError(f"{p}: PLY header line {no}: a property before any element")
            e = elements[-1]
            if len(w) == 5 and w[1] == "list" and w[2] in PLY_TYPES and w[3] in PLY_TYPES:
                e["props"].append((w[4], PLY_TYPES[w[3]]))
                e["lists"][w[4]] = (PLY_TYPES[w[2]], PLY_TYPES[w[3]])
            elif len(w) == 3 and w[1] in PLY_TYPES:
                e["props"].append((w[2], PLY_TYPES[w[1]]))
            else:
                raise InputFileError(
                    f"{p}: PLY header line {no} '{line.strip()}': expected 'property TYPE NAME' or "
                    f"'property list TYPE TYPE NAME' with TYPE one of {', '.join(PLY_TYPES)}"
                )
        else:
            raise InputFileError(f"{p}: PLY header line {no} '{line.strip()[:60]}' is not a PLY header line")
    if fmt is None:
        raise InputFileError(f"{p}: the PLY header has no 'format' line")
    els = tuple(PlyElement(e["name"], e["count"], tuple(e["props"]), e["lists"]) for e in elements)
    vert = next((k for k, e in enumerate(els) if e.name == "vertex"), None)
    if vert is None:
        raise InputFileError(f"{p}: the PLY header declares no 'vertex' element (expected the points)")
    ve = els[vert]
    names = [n for n, _ in ve.properties]
    missing = [c for c in XYZ if c not in names]
    if missing:
        raise InputFileError(
            f"{p}: the PLY vertex element has no {'/'.join(missing)} property (it has {', '.join(names) or 'none'})"
        )
    lists_xyz = [c for c in XYZ if c in ve.list_types]
    if lists_xyz:
        raise InputFileError(
            f"{p}: the PLY vertex coordinates {', '.join(lists_xyz)} are lists, expected scalars"
        )
    base = CloudHeader(
        p,
        "ply",
        fmt,
        ve.count,
        data_offset,
        size,
        values_per_point=len(ve.properties),
        ply_elements=els,
    )
    if fmt == "ascii":
        # each value takes at least one character and one separator
        need = sum(e.count * len(e.properties) for e in els) * 2 - 1
        if size - data_offset < need:
            raise InputFileError(
                f"{p}: the PLY header declares {ve.count} vertices ({_elements_text(els)}), but the "
                f"{size - data_offset} bytes after the header cannot hold them (at least {need} "
                "expected): the file is truncated or its header over-claims"
            )
        return base
    order = "<" if fmt == "binary_little_endian" else ">"
    before = els[:vert]
    # bytes at least needed: fixed elements in full, list elements with empty lists
    need = sum(e.count * _min_size(e) for e in els)
    have = size - data_offset
    if have < need:
        others = f"; with {_elements_text(els)}, at least {need}" if len(els) > 1 else ""
        raise InputFileError(
            f"{p}: truncated or over-claimed PLY: the header declares {ve.count} vertices of "
            f"{_min_size(ve)} bytes ({ve.count * _min_size(ve)} bytes of data{others}), the file holds "
            f"{have} bytes after the header ({max(have, 0) // max(_min_size(ve), 1)} vertices' worth)"
        )
    if not ve.fixed or not all(e.fixed for e in before):
        return base  # only RPly can walk list properties before / inside the vertices
    rec = ve.record(order)
    off = data_offset + sum(e.count * e.record(order).itemsize for e in before)
    trailing = have - need if all(e.fixed for e in els) else 0
    xyz = tuple(f"{names.index(c)}:{c}" for c in XYZ)
    return CloudHeader(
        p,
        "ply",
        fmt,
        ve.count,
        data_offset,
        size,
        record=rec,
        xyz=xyz,  # type: ignore[arg-type]
        points_offset=off,
        trailing=trailing,
        values_per_point=len(ve.properties),
        ply_elements=els,
    )


def _min_size(e: PlyElement) -> int:
    return sum(
        np.dtype(e.list_types[n][0]).itemsize if n in e.list_types else np.dtype(t).itemsize
        for n, t in e.properties
    )


def _elements_text(els) -> str:
    return ", ".join(f"{e.count} {e.name}" for e in els)


# ------------------------------------------------------------------------------------------ PCD
def _pcd_header(p: Path, head: bytes, size: int) -> CloudHeader:
    hdr: dict = {}
    pos = 0
    data_offset = None
    no = 0
    while pos < len(head):
        nl = head.find(b"\n", pos)
        if nl < 0:
            break
        raw = head[pos:nl]
        pos = nl + 1
        no += 1
        try:
            line = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            raise InputFileError(
                f"{p} could not be read as a point cloud: not a PCD file (line {no} of its header is not ASCII text; expected "
                "VERSION, FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS, DATA)"
            ) from None
        if not line or line.startswith("#"):
            continue
        w = line.split()
        key = w[0]
        if key not in (
            "VERSION",
            "FIELDS",
            "COLUMNS",
            "SIZE",
            "TYPE",
            "COUNT",
            "WIDTH",
            "HEIGHT",
            "VIEWPOINT",
            "POINTS",
            "DATA",
        ):
            raise InputFileError(
                f"{p} could not be read as a point cloud: not a PCD file (header line {no} '{line[:60]}' is not one of VERSION, FIELDS, "
                "SIZE, TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS, DATA)"
            )
        hdr["FIELDS" if key == "COLUMNS" else key] = w[1:]
        if key == "DATA":
            data_offset = pos
            break
    if data_offset is None:
        raise InputFileError(
            f"{p}: PCD header without a 'DATA' line (expected DATA ascii|binary|binary_compressed)"
        )
    fields = hdr.get("FIELDS")
    if not fields:
        raise InputFileError(f"{p}: the PCD header has no FIELDS line")
    nf = len(fields)
    sizes = _ints(p, hdr, "SIZE", nf, [4] * nf)
    types = hdr.get("TYPE", ["F"] * nf)
    if len(types) != nf:
        raise InputFileError(f"{p}: PCD TYPE has {len(types)} entries for {nf} FIELDS")
    counts = _ints(p, hdr, "COUNT", nf, [1] * nf)
    width = _ints(p, hdr, "WIDTH", 1, [None])[0]
    height = _ints(p, hdr, "HEIGHT", 1, [1])[0]
    points = _ints(p, hdr, "POINTS", 1, [None])[0]
    if points is None:
        if width is None:
            raise InputFileError(f"{p}: the PCD header has neither POINTS nor WIDTH")
        points = width * height
    elif width is not None and width * height != points:
        raise InputFileError(
            f"{p}: inconsistent PCD header: POINTS {points}, but WIDTH x HEIGHT = {width} x {height} = "
            f"{width * height}"
        )
    missing = [c for c in XYZ if c not in fields]
    if missing:
        raise InputFileError(f"{p}: the PCD has no {'/'.join(missing)} field (FIELDS {' '.join(fields)})")
    for c in XYZ:
        if counts[fields.index(c)] < 1:
            raise InputFileError(f"{p}: PCD field '{c}' has COUNT 0, expected 1 or more")
    big = [(f, k) for f, k in zip(fields, counts) if k > MAX_PCD_COUNT]
    if big:  # NumPy cannot make a record field of 2**31 values (and no cloud has such a field)
        raise InputFileError(
            f"{p}: PCD field '{big[0][0]}' has COUNT {big[0][1]}, expected at most {MAX_PCD_COUNT}"
        )
    data = (hdr["DATA"] or ["ascii"])[0].lower()
    if data not in ("ascii", "binary", "binary_compressed"):
        raise InputFileError(f"{p}: PCD 'DATA {data}': expected ascii, binary or binary_compressed")
    codes = []
    for name, t, s in zip(fields, types, sizes):
        code = PCD_TYPES.get((t.upper(), s))
        if code is None:
            raise InputFileError(
                f"{p}: PCD field '{name}' has TYPE {t} SIZE {s}: expected I or U of 1, 2, 4, 8 bytes or F of 4, 8"
            )
        codes.append(code)
    normals = [c for c in ("normal_x", "normal_y", "normal_z") if c in fields]
    if data != "binary" and 0 < len(normals) < 3:
        # Open3D writes the normal fields it finds into normals it only allocates for all three
        raise InputFileError(
            f"{p}: PCD with {'/'.join(normals)} but not all of normal_x, normal_y, normal_z: Open3D (the "
            f"reader of DATA {data}) crashes on such files; save it as DATA binary or drop the field"
        )
    base = CloudHeader(p, "pcd", data, points, data_offset, size, values_per_point=sum(counts))
    if data == "ascii":
        need = points * sum(counts) * 2 - 1
        if size - data_offset < need:
            raise InputFileError(
                f"{p}: the PCD header declares {points} points of {sum(counts)} values, but the "
                f"{size - data_offset} bytes after the header cannot hold them (at least {need} "
                "expected): the file is truncated or its header over-claims"
            )
        return base
    rec = np.dtype(
        [
            (f"{i}:{n}", "<" + c) if k == 1 else (f"{i}:{n}", "<" + c, (k,))
            for i, (n, c, k) in enumerate(zip(fields, codes, counts))
        ]
    )
    have = size - data_offset
    if data == "binary_compressed":
        if have < 8:
            raise InputFileError(
                f"{p}: truncated binary_compressed PCD: no compressed-size words after the header"
            )
        comp, raw = np.frombuffer(_read_at(p, data_offset, 8), "<u4")
        if raw != points * rec.itemsize:
            raise InputFileError(
                f"{p}: binary_compressed PCD: {raw} uncompressed bytes declared, {points} points x "
                f"{rec.itemsize} bytes = {points * rec.itemsize} expected"
            )
        if have - 8 < comp:
            raise InputFileError(
                f"{p}: truncated binary_compressed PCD: {comp} compressed bytes declared, {have - 8} in the file"
            )
        wide = [c for c in XYZ if codes[fields.index(c)][1] == "8"]
        if wide:
            raise InputFileError(
                f"{p}: binary_compressed PCD with 8-byte {'/'.join(wide)}: Open3D (the reader of "
                "compressed PCD) reads such fields as 0; save it as DATA binary or ascii"
            )
        return CloudHeader(
            p,
            "pcd",
            data,
            points,
            data_offset,
            size,
            trailing=have - 8 - int(comp),
            values_per_point=sum(counts),
        )
    need = points * rec.itemsize
    if have < need:
        raise InputFileError(
            f"{p}: truncated or over-claimed PCD: the header declares {points} points of {rec.itemsize} "
            f"bytes ({need} bytes of data), the file holds {have} bytes after the header "
            f"({have // rec.itemsize} points' worth)"
        )
    xyz = tuple(f"{fields.index(c)}:{c}" for c in XYZ)
    return CloudHeader(
        p,
        "pcd",
        data,
        points,
        data_offset,
        size,
        record=rec,
        xyz=xyz,  # type: ignore[arg-type]
        points_offset=data_offset,
        trailing=have - need,
        values_per_point=sum(counts),
    )


def _ints(p: Path, hdr: dict, key: str, n: int, default: list) -> list:
    if key not in hdr:
        return default
    v = hdr[key]
    if len(v) != n or not all(x.isdigit() for x in v):
        raise InputFileError(
            f"{p}: PCD {key} '{' '.join(v)}': expected {n} non-negative integer{'s' if n > 1 else ''}"
        )
    return [int(x) for x in v]


def _read_at(p: Path, offset: int, n: int) -> bytes:
    with open(p, "rb") as fh:
        fh.seek(offset)
        return fh.read(n)


# ---------------------------------------------------------------------------------- binary data
def read_binary_points(h: CloudHeader) -> np.ndarray:
    """x, y, z [m] of a binary PLY / PCD whose header :func:`read_header` checked (``h.fast``),
    as a float64 (n, 3) array: one strided copy out of a read-only memory map of the file."""
    if h.record is None or h.xyz is None or h.points_offset is None:
        raise ValueError(f"{h.path}: not a layout the binary reader reads")
    n, rec = h.n_points, h.record
    out = np.empty((n, 3))
    if n == 0:
        return out
    fields: dict = dict(rec.fields or {})
    kinds = [fields[c][0] for c in h.xyz]
    offs = [int(fields[c][1]) for c in h.xyz]
    with open(h.path, "rb") as fh:
        mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    if len(mm) < h.points_offset + n * rec.itemsize:  # cut since its header was checked
        mm.close()
        raise InputFileError(f"{h.path} changed while it was read (it is shorter than its header says now)")
    try:
        base = kinds[0].base
        if all(k.base == base for k in kinds) and offs[1] - offs[0] == offs[2] - offs[1] != 0:
            # x, y, z equally spaced in the record (e.g. x y z first, then other properties): one copy
            view = np.ndarray(
                (n, 3),
                base,
                buffer=mm,
                offset=h.points_offset + offs[0],
                strides=(rec.itemsize, offs[1] - offs[0]),
            )
            out[:] = view
        else:
            view = np.frombuffer(mm, dtype=rec, count=n, offset=h.points_offset)
            for k, name in enumerate(h.xyz):
                col = view[name]
                out[:, k] = col if col.ndim == 1 else col[:, 0]
            del col
        del view
    finally:
        with contextlib.suppress(BufferError):  # a view still alive after an interrupt: GC closes it
            mm.close()
    return out


# ------------------------------------------------------------------------------------ ASCII body
_NUMERIC = np.zeros(256, bool)
for _c in b"0123456789+-.eEnNaAiIfFtTyYxX \t\r\n":
    _NUMERIC[_c] = True


def check_ascii(h: CloudHeader, chunk: int = 1 << 24) -> int:
    """Check an ASCII PLY / PCD body against its header before Open3D reads it: only numbers and
    whitespace; PCD: at least ``n_points`` rows, each of at least ``values_per_point`` numbers;
    PLY (vertices first, one per line, as writers do): the vertex rows each of that many numbers,
    else the whole body exactly the declared number of values; a body whose last declared row
    does not end with a newline or a space is refused (a file cut inside a number reads as a
    shorter number). Raises InputFileError; returns
    the number of rows past the declared data (ignored by Open3D; 0 when unknown). Reads the
    body in chunks of ``chunk`` bytes (bounded memory)."""
    counts = _ascii_rows(h, chunk)
    extra = _ascii_extra(h, counts)
    if extra == 0 and _cut_in_a_value(h):
        raise InputFileError(
            f"{h.path}: truncated ASCII {h.kind.upper()}: its last data line does not end with a newline, "
            "so its last value may be cut short (if the file is complete, end it with a newline)"
        )
    return extra


def _cut_in_a_value(h: CloudHeader) -> bool:
    """Whether the file ends inside a value (its last byte is neither whitespace nor a newline):
    a file cut mid-number ("99" -> "9") that only the missing final newline gives away."""
    if h.file_size <= h.data_offset:
        return False
    last = _read_at(h.path, h.file_size - 1, 1)
    return last not in (b"\n", b"\r", b" ", b"\t", b"")


def _ascii_extra(h: CloudHeader, counts: np.ndarray) -> int:
    rows = counts[counts > 0]
    P = h.values_per_point
    n = h.n_points
    if h.kind == "pcd":
        short = np.flatnonzero((counts > 0) & (counts < P))
        if short.size:
            raise InputFileError(
                f"{h.path}: ASCII PCD data line {int(short[0]) + 1} has {int(counts[short[0]])} values, "
                f"expected {P} (FIELDS x COUNT)"
            )
        if rows.size < n:
            raise InputFileError(
                f"{h.path}: truncated or over-claimed ASCII PCD: the header declares {n} points, the file "
                f"holds {rows.size} rows"
            )
        return int(rows.size - n)
    els = h.ply_elements
    total = int(rows.sum())
    fixed = all(e.fixed for e in els)
    expected = sum(e.count * len(e.properties) for e in els) if fixed else None
    first_vertex = bool(els) and els[0].name == "vertex"
    if first_vertex and rows.size >= n and bool((rows[:n] == P).all()):
        if expected is not None and total < expected:
            raise InputFileError(
                f"{h.path}: truncated ASCII PLY: the header declares {_elements_text(els)} "
                f"({expected} values), the file holds {total}"
            )
        return int(rows.size - n) if len(els) == 1 else 0
    if expected is not None and total == expected:
        return 0
    if first_vertex:
        bad_rows = np.flatnonzero(rows[:n] != P)
        if bad_rows.size:
            k = int(bad_rows[0])
            line = int(np.flatnonzero(counts > 0)[k]) + 1
            raise InputFileError(
                f"{h.path}: ASCII PLY data line {line} (vertex {k}) has {int(rows[k])} values, expected "
                f"{P} ({', '.join(name for name, _ in els[0].properties)})"
            )
    raise InputFileError(
        f"{h.path}: truncated or over-claimed ASCII PLY: the header declares {_elements_text(els)}, "
        f"the file holds {total} values" + (f" ({expected} expected)" if expected is not None else "")
    )


def _ascii_rows(h: CloudHeader, chunk: int) -> np.ndarray:
    """Values per line of the ASCII body (lines counted from the first after the header); raises
    InputFileError at the first character that cannot be part of a number."""
    parts = []
    line0 = 0
    carry = b""
    with open(h.path, "rb") as fh:
        fh.seek(h.data_offset)
        while True:
            block = fh.read(chunk)
            data = carry + block
            if not block:
                if data:
                    parts.append(_check_block(h, data, line0))
                break
            cut = data.rfind(b"\n") + 1
            if cut == 0:
                carry = data
                continue
            parts.append(_check_block(h, data[:cut], line0))
            line0 += parts[-1].size
            carry = data[cut:]
    return np.concatenate(parts) if parts else np.zeros(0, np.int64)


def _check_block(h: CloudHeader, data: bytes, line0: int) -> np.ndarray:
    """Values per line of whole lines ``data`` (the last may lack its newline)."""
    body = np.frombuffer(data, np.uint8)
    bad = ~_NUMERIC[body]
    if bad.any():
        i = int(np.argmax(bad))
        line = line0 + int(np.count_nonzero(body[:i] == 10)) + 1
        raise InputFileError(
            f"{h.path}: ASCII {h.kind.upper()} data line {line} holds '{_line_at(body, i)}': expected "
            "numbers separated by spaces (a damaged or mixed file?)"
        )
    space = (body == 32) | (body == 9) | (body == 13) | (body == 10)
    start = ~space
    start[1:] &= space[:-1]
    nl = np.flatnonzero(body == 10)
    ends = nl if (nl.size and nl[-1] == body.size - 1) else np.r_[nl, body.size - 1]
    csum = np.cumsum(start, dtype=np.int64)
    return np.diff(np.r_[0, csum[ends]])


def _line_at(body: np.ndarray, i: int) -> str:
    a = i
    while a > 0 and body[a - 1] != 10 and i - a < 40:
        a -= 1
    b = i
    while b < body.size and body[b] != 10 and b - i < 40:
        b += 1
    return bytes(body[a:b]).decode("ascii", "replace").strip()
