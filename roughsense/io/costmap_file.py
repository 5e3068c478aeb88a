"""The lossless cost-map file (``.npz``): every layer, the geometry and the metadata round-trip exactly.

    >>> p = save_costmap(cm, "out/costmap.npz")     # atomic
    >>> back = load_costmap(p)

The file holds one float32 array per layer (``layer__<name>``) and a JSON ``header``: format name
``roughsense-costmap``, :data:`FORMAT_VERSION`, the geometry, the layer names and the metadata
(made JSON-able by :func:`to_jsonable`, which the other JSON outputs of a run use too). It is a
plain ``.npz`` (``numpy.load`` reads it), deflated at zlib level :data:`COMPRESS_LEVEL` (1: about
twice as fast as ``numpy.savez_compressed``'s 6 for files ~10 % larger; files of either level read
the same way).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry
from roughsense.errors import CostMapError, InputFileError
from roughsense.io.atomic import atomic_path

FORMAT_VERSION = 1
#: zlib level of the layers (1 = fastest deflate; NaN-heavy float32 layers still shrink ~4x)
COMPRESS_LEVEL = 1


def to_jsonable(v):
    """``v`` with NumPy scalars and arrays turned into Python numbers and lists, tuples into lists
    and dict keys into strings (for ``json.dumps``)."""
    if isinstance(v, dict):
        return {str(k): to_jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [to_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def save_costmap(costmap: CostMap, path: str | os.PathLike) -> Path:
    """Write ``costmap`` as a lossless ``.npz`` (atomic); a path without ``.npz`` gets it. Returns the path."""
    p = Path(path)
    if p.suffix != ".npz":
        p = p.with_suffix(".npz")
    for q in p.parents:
        if q.exists():
            if not q.is_dir():
                raise InputFileError(f"cannot write {p}: {q} is an existing file, not a folder")
            break
    header = {
        "format": "roughsense-costmap",
        "version": FORMAT_VERSION,
        "geometry": costmap.geometry.to_dict(),
        "layers": costmap.names,
        "meta": to_jsonable(costmap.meta),
    }
    arrays = {"header": np.array(json.dumps(header))}
    arrays.update((f"layer__{n}", a) for n, a in costmap.layers.items())
    with atomic_path(p) as tmp, open(tmp, "wb") as fh:
        write_npz(fh, arrays)
    return p


def write_npz(fh, arrays: dict[str, np.ndarray], level: int = COMPRESS_LEVEL) -> None:
    """``arrays`` as an ``.npz`` into the binary file ``fh`` (what ``numpy.savez_compressed`` writes,
    at zlib ``level``; no pickles)."""
    import zipfile

    with zipfile.ZipFile(
        fh, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=level, allowZip64=True
    ) as zf:
        for name, a in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(a), allow_pickle=False)


def load_costmap(path: str | os.PathLike) -> CostMap:
    """Read a cost map written by :func:`save_costmap`."""
    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"cost map file {p} does not exist")
    try:
        sizes = _member_sizes(p)
        with np.load(p, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            if not isinstance(header, dict) or header.get("format") != "roughsense-costmap":
                fmt = header.get("format") if isinstance(header, dict) else type(header).__name__
                raise CostMapError(f"{p} is not a RoughSense cost map (format {str(fmt)[:40]!r})")
            geometry = GridGeometry.from_dict(header["geometry"])
            layers = {}
            limit = geometry.size * 8 + 4096  # float64 at most, and the .npy header
            for n in header["layers"]:
                if sizes.get(f"layer__{n}.npy", 0) > limit:
                    raise CostMapError(
                        f"{p}: layer {str(n)[:40]!r} would take {sizes[f'layer__{n}.npy'] / 1e6:.3g} MB once "
                        f"uncompressed, more than the {geometry.shape} grid of its header can hold; refused"
                    )
                a = z[f"layer__{n}"]
                if a.dtype.kind not in "fiub" or a.shape != geometry.shape:
                    raise CostMapError(
                        f"{p}: layer {str(n)[:40]!r} is {a.dtype} of shape {a.shape}, expected numbers "
                        f"of the grid's shape {geometry.shape}"
                    )
                layers[n] = a
    except CostMapError:
        raise
    except Exception as e:  # zipfile / pickle / key errors from a foreign or damaged file
        msg = " ".join(f"{type(e).__name__}: {e}".split())[:200]
        raise InputFileError(f"{p} is not a readable RoughSense cost map (.npz): {msg}") from None
    return CostMap(geometry, layers, header.get("meta", {}))


#: Largest uncompressed size of a cost-map file, and of its JSON header: checked from the zip
#: directory before anything is loaded (each layer is also checked against the header's grid).
MAX_COSTMAP_BYTES = 8 << 30
MAX_HEADER_BYTES = 16 << 20


def _member_sizes(p: Path) -> dict:
    """``{member: uncompressed size}`` of an npz; refuses one that would expand beyond
    :data:`MAX_COSTMAP_BYTES` (e.g. a zip bomb) or whose header is beyond :data:`MAX_HEADER_BYTES`."""
    import zipfile

    with zipfile.ZipFile(p) as zf:
        sizes = {i.filename: i.file_size for i in zf.infolist()}
    total, size = sum(sizes.values()), p.stat().st_size
    if total > MAX_COSTMAP_BYTES or sizes.get("header.npy", 0) > MAX_HEADER_BYTES:
        raise CostMapError(
            f"{p}: its arrays would take {total / 1e9:.3g} GB once uncompressed ({total / max(size, 1):.0f} x "
            f"the {size / 1e6:.3g} MB file); refused (at most {MAX_COSTMAP_BYTES / 1e9:.3g} GB, header "
            f"{MAX_HEADER_BYTES >> 20} MB)"
        )
    return sizes


__all__ = ["FORMAT_VERSION", "COMPRESS_LEVEL", "save_costmap", "load_costmap", "write_npz", "to_jsonable"]
