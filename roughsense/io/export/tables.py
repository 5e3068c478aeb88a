"""Cost maps as files of cells: CSV / Parquet tables (one row per cell) and the lossless ``.npz``.

A table has the columns row, col, kx, ky, x, y [m] (cell centre) and one per layer
(:meth:`~roughsense.core.costmap.CostMap.to_dataframe`); unknown values are empty (CSV) / NaN.
``npz`` is :func:`roughsense.io.costmap_file.save_costmap`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry
from roughsense.errors import ArgumentError, CostMapError, InputFileError
from roughsense.io.atomic import atomic_path

TABLE_FORMATS = ("csv", "parquet")


def write_table(
    costmap: CostMap, path: str | os.PathLike, fmt: str | None = None, known_only: str | None = None
) -> Path:
    """One row per cell (row, col, kx, ky, x, y [m], every layer) as CSV or Parquet (atomic)."""
    p = Path(path)
    fmt = fmt or ("parquet" if p.suffix.lower() in (".parquet", ".pq") else "csv")
    if fmt not in TABLE_FORMATS:
        raise ArgumentError(f"table format '{fmt}': expected one of {', '.join(TABLE_FORMATS)}")
    df = costmap.to_dataframe(known_only=known_only)
    with atomic_path(p) as tmp:
        if fmt == "parquet":
            try:
                df.to_parquet(tmp, index=False)
            except ImportError as e:
                raise CostMapError(f"Parquet output needs pyarrow (pip install pyarrow): {e}") from None
        else:
            df.to_csv(tmp, index=False, float_format="%.9g")
    return p


def read_table(path: str | os.PathLike, resolution: float, frame: str = "map") -> CostMap:
    """A CostMap back from a cell table written by :func:`write_table` (needs the resolution)."""
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"cell table {p} does not exist")
    df = pd.read_parquet(p) if p.suffix.lower() in (".parquet", ".pq") else pd.read_csv(p)
    for c in ("kx", "ky"):
        if c not in df.columns:
            raise InputFileError(f"{p}: missing column '{c}' of a RoughSense cell table")
    kx, ky = df["kx"].to_numpy(np.int64), df["ky"].to_numpy(np.int64)
    g = GridGeometry.from_keys(int(kx.min()), int(ky.min()), int(kx.max()), int(ky.max()), resolution, frame)
    names = [c for c in df.columns if c not in ("row", "col", "kx", "ky", "x", "y")]
    cm = CostMap.empty(g, names)
    r, c = ky - g.index0[1], kx - g.index0[0]
    for n in names:
        cm.layers[n][r, c] = df[n].to_numpy(np.float32)
    return cm


__all__ = ["TABLE_FORMATS", "write_table", "read_table"]
