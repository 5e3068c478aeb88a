"""The lossless cost-map file (``.npz``): every layer, the geometry and the metadata round-trip exactly.

    >>> p = save_costmap(cm, "out/costmap.npz")     # atomic
    >>> back = load_costmap(p)

The file holds one float32 array per layer (``layer__<name>``) and a JSON ``header``: format name
``roughsense-costmap``, :data:`FORMAT_VERSION`, the geometry, the layer names and the metadata
(made JSON-able by :func:`to_jsonable`, which the other JSON outputs of a run use too).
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
    header = {
        "format": "roughsense-costmap",
        "version": FORMAT_VERSION,
        "geometry": costmap.geometry.to_dict(),
        "layers": costmap.names,
        "meta": to_jsonable(costmap.meta),
    }
    arrays = {f"layer__{n}": a for n, a in costmap.layers.items()}
    with atomic_path(p) as tmp, open(tmp, "wb") as fh:
        # the layer__* keys never collide with savez's allow_pickle, which the stub cannot know
        np.savez_compressed(fh, header=np.array(json.dumps(header)), **arrays)  # type: ignore[arg-type]
    return p


def load_costmap(path: str | os.PathLike) -> CostMap:
    """Read a cost map written by :func:`save_costmap`."""
    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"cost map file {p} does not exist")
    try:
        with np.load(p, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            if header.get("format") != "roughsense-costmap":
                raise CostMapError(f"{p} is not a RoughSense cost map (format {header.get('format')!r})")
            layers = {n: z[f"layer__{n}"] for n in header["layers"]}
    except CostMapError:
        raise
    except Exception as e:  # zipfile / pickle / key errors from a foreign or damaged file
        raise InputFileError(f"{p} is not a readable RoughSense cost map (.npz): {e}") from None
    return CostMap(GridGeometry.from_dict(header["geometry"]), layers, header.get("meta", {}))


__all__ = ["FORMAT_VERSION", "save_costmap", "load_costmap", "to_jsonable"]
