"""The tiled cost-map format: a map too large to hold (or to write) as one ``.npz``, as a folder
of tiles on the cell lattice, read whole, by region, or as a coarse overview.

    folder/            (``<stem>_costmap.tiles``, :func:`roughsense.io.runfolder.map_tiles`)
      index.json       format, version, whole-map geometry, tile edge [cells], layers, the value of
                       cells outside every stored tile, metadata, and one entry per stored tile
      tile_<tx>_<ty>.npz   one lossless cost map (:mod:`roughsense.io.costmap_file`) per tile

Tile ``(tx, ty)`` holds the cells with lattice keys ``tx * T <= kx < (tx + 1) * T`` and
``ty * T <= ky < (ty + 1) * T`` (``T = tile_cells``) that lie inside the whole-map geometry, so
tiles never overlap and reading them back is a slice copy per tile. A tile with no points is not
stored: its cells take the ``fill`` values (NaN for the estimates, 0 points, status empty). The
index is written last (atomically): a folder without one is incomplete. Each tile entry may
carry its points and the rectangle of its known cells (``known``): a reader assembles only what
holds something.

A block-sparse map (:class:`~roughsense.core.blocks.BlockCostMap`: ``roughsense map`` of a cloud
whose rectangle is too large for one dense grid) is stored the same way (one tile per block,
``made.block_sparse``): :func:`save_block_costmap`. Reading a map whole never allocates more than
:data:`MAX_LOAD_CELLS` cells: :func:`load_tiled_costmap` reads a block-sparse or too-large map as
the region of its known cells (plus a margin), and refuses in one line when even that is too large.

    >>> tm = TiledCostMap("out/site_costmap.tiles")
    >>> tm.geometry, tm.names, len(tm.tiles)
    >>> cm = tm.read()                                   # the whole map (a CostMap)
    >>> cm = tm.read(bbox=(x0, y0, x1, y1), layers=["v_pc"])   # a region [m]
    >>> ov = tm.overview("v_pc", max_cells=1_000_000)    # block means on a coarser lattice
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roughsense.core.blocks import (
    BlockCostMap,
    bbox_geometry,
    block_geometry,
    check_read_size,
    intersection,
    paste,
)
from roughsense.core.cells import MAX_DENSE_CELLS
from roughsense.core.costmap import CROP_MARGIN_M, CostMap
from roughsense.core.grid import GridGeometry
from roughsense.errors import CostMapError, InputFileError
from roughsense.io.atomic import atomic_write_text
from roughsense.io.costmap_file import save_costmap, to_jsonable

TILES_FORMAT = "roughsense-costmap-tiles"
TILES_VERSION = 1
INDEX = "index.json"
#: most cells a tiled map is assembled into when read whole (11 layers: 1.1 GB)
MAX_LOAD_CELLS = MAX_DENSE_CELLS


def tile_file(tx: int, ty: int) -> str:
    """The file of tile ``(tx, ty)`` in a tiles folder."""
    return f"tile_{tx}_{ty}.npz"


def tile_of_keys(kx, ky, tile_cells: int):
    """Tile indices ``(tx, ty)`` of lattice keys (floor division: negative keys included)."""
    return np.floor_divide(kx, tile_cells), np.floor_divide(ky, tile_cells)


def tile_geometry(tx: int, ty: int, tile_cells: int, whole: GridGeometry) -> GridGeometry | None:
    """The cells of tile ``(tx, ty)`` inside ``whole`` (None if they do not meet)."""
    return block_geometry(tx, ty, tile_cells, whole)


def write_tile(folder: str | os.PathLike, tx: int, ty: int, costmap: CostMap) -> Path:
    """Write one tile (atomic); returns its path."""
    return save_costmap(costmap, Path(folder) / tile_file(tx, ty))


def write_index(
    folder: str | os.PathLike,
    geometry: GridGeometry,
    tile_cells: int,
    layers: Sequence[str],
    fill: dict[str, float],
    tiles: Iterable[tuple[int, int]],
    meta: dict | None = None,
    extra: dict | None = None,
    info: dict[tuple[int, int], dict] | None = None,
) -> Path:
    """Write the index of a tiles folder whose tiles (``(tx, ty)`` of the stored ones) are
    written; ``extra``: free-form information on how the map was made (not the map's meta);
    ``info``: per tile, e.g. ``points`` and ``known`` (:func:`tile_info`)."""
    folder = Path(folder)
    entries = []
    for tx, ty in sorted(tiles):
        g = tile_geometry(tx, ty, tile_cells, geometry)
        if g is None:
            raise CostMapError(f"tile ({tx}, {ty}) lies outside the map {geometry}")
        entries.append(
            {
                "tx": int(tx),
                "ty": int(ty),
                "file": tile_file(tx, ty),
                "geometry": g.to_dict(),
                **to_jsonable((info or {}).get((tx, ty), {})),
            }
        )
    index = {
        "format": TILES_FORMAT,
        "version": TILES_VERSION,
        "geometry": geometry.to_dict(),
        "tile_cells": int(tile_cells),
        "layers": list(layers),
        "fill": {k: (None if not math.isfinite(v) else float(v)) for k, v in fill.items()},
        "meta": to_jsonable(meta or {}),
        "tiles": entries,
        **({"made": to_jsonable(extra)} if extra else {}),
    }
    return atomic_write_text(folder / INDEX, json.dumps(index, indent=1))


def tile_info(costmap: CostMap, points: int | None = None) -> dict:
    """The index entry's extras of a tile: its points and the rectangle of its known cells (the
    score layers present; None when no cell is known)."""
    k = costmap.known_geometry()
    out: dict = {"known": None if k is None else k.to_dict()}
    if points is not None:
        out["points"] = int(points)
    return out


def save_block_costmap(bcm: BlockCostMap, folder: str | os.PathLike, extra: dict | None = None) -> Path:
    """Write a block-sparse cost map as a tiles folder (one tile per block, the index last);
    returns the folder. Written beside it and renamed into place at the end: an earlier folder
    stays whole until the new one is complete."""
    import shutil

    folder = Path(folder)
    _remove_stale_stages(folder)
    stage = folder.with_name(f".{folder.name}.{os.getpid()}.partial")
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir(parents=True)
    try:
        info = {}
        for (bx, by), cm in bcm.blocks.items():
            write_tile(stage, bx, by, cm)
            info[(bx, by)] = tile_info(cm, bcm.points.get((bx, by)))
        made = {
            "block_sparse": True,
            "blocks": bcm.n_blocks,
            "stored_cells": bcm.stored_cells,
            **(extra or {}),
        }
        write_index(
            stage, bcm.geometry, bcm.block_cells, bcm.names, bcm.fill, bcm.blocks, bcm.meta, made, info
        )
        old = folder.with_name(f".{folder.name}.{os.getpid()}.old")
        if folder.exists():
            folder.rename(old)
        stage.rename(folder)
        shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return folder


def _remove_stale_stages(folder: Path) -> None:
    """Remove the staging folders of ``folder`` left by a process that no longer runs (killed)."""
    import shutil

    if not folder.parent.is_dir():
        return
    for p in folder.parent.glob(f".{folder.name}.*"):
        pid = p.name[len(folder.name) + 2 :].split(".")[0]
        if not (pid.isdigit() and p.suffix in (".partial", ".old")):
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(p, ignore_errors=True)
        except OSError:  # another user's process: alive
            pass


def is_tiled(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a tiles folder (or its ``index.json``)."""
    p = Path(path)
    if p.is_file() and p.name == INDEX:
        p = p.parent
    idx = p / INDEX
    if not idx.is_file():
        return False
    try:
        return json.loads(idx.read_text()).get("format") == TILES_FORMAT
    except (OSError, ValueError, AttributeError):
        return False


@dataclass(frozen=True)
class Tile:
    """A stored tile: its indices, file and geometry."""

    tx: int
    ty: int
    path: Path
    geometry: GridGeometry
    known: GridGeometry | None = None  #: rectangle of the known cells (None: none known)
    points: int | None = None


class TiledCostMap:
    """A tiles folder opened for reading (the index only; tiles are read on demand)."""

    def __init__(self, path: str | os.PathLike):
        p = Path(path)
        if p.is_file() and p.name == INDEX:
            p = p.parent
        idx = p / INDEX
        if not p.is_dir():
            raise InputFileError(f"tiled cost map {p} does not exist (expected a folder with {INDEX})")
        if not idx.is_file():
            raise InputFileError(f"{p} holds no {INDEX}: not a tiled cost map, or one still being written")
        try:
            index = json.loads(idx.read_text())
        except (OSError, ValueError) as e:
            raise InputFileError(f"{idx} is not readable JSON: {e}") from None
        if not isinstance(index, dict) or index.get("format") != TILES_FORMAT:
            raise CostMapError(f"{p} is not a RoughSense tiled cost map (format {index.get('format')!r})")
        if int(index.get("version", 0)) > TILES_VERSION:
            raise CostMapError(
                f"{p}: tiled cost map version {index.get('version')} is newer than this RoughSense reads "
                f"({TILES_VERSION})"
            )
        self.path = p
        self.index = index
        self.geometry = GridGeometry.from_dict(index["geometry"])
        self.tile_cells = int(index["tile_cells"])
        self.names: list[str] = list(index["layers"])
        self.fill = {k: (np.nan if v is None else float(v)) for k, v in index.get("fill", {}).items()}
        self.meta: dict = dict(index.get("meta", {}))
        self.tiles = [_tile(p, t) for t in index["tiles"]]

    def __repr__(self) -> str:
        g = self.geometry
        return (
            f"TiledCostMap({self.path}, {g.nx} x {g.ny} cells of {g.resolution} m, {len(self.tiles)} tiles)"
        )

    def _empty(self, geometry: GridGeometry, names: Sequence[str]) -> dict[str, np.ndarray]:
        return {n: np.full(geometry.shape, self.fill.get(n, np.nan), np.float32) for n in names}

    def _load(self, tile: Tile, names: Sequence[str]) -> dict[str, np.ndarray]:
        try:
            with np.load(tile.path, allow_pickle=False) as z:
                return {n: z[f"layer__{n}"] for n in names}
        except FileNotFoundError:
            raise InputFileError(f"{self.path}: tile file {tile.path.name} is missing") from None
        except Exception as e:  # zipfile / key errors from a damaged tile
            raise InputFileError(f"{tile.path} is not a readable cost-map tile: {e}") from None

    def read(
        self,
        bbox: tuple[float, float, float, float] | None = None,
        layers: Sequence[str] | None = None,
        geometry: GridGeometry | None = None,
        max_cells: int = MAX_LOAD_CELLS,
    ) -> CostMap:
        """The cost map of the whole map, of the cells meeting ``bbox = (xmin, ymin, xmax, ymax)``
        [m], or of ``geometry`` (a grid of the same lattice), with ``layers`` (default all); a
        one-line CostMapError beyond ``max_cells`` cells (see :func:`load_tiled_costmap`)."""
        names = list(layers) if layers is not None else list(self.names)
        unknown = [n for n in names if n not in self.names]
        if unknown:
            raise CostMapError(
                f"{self.path}: no layer {', '.join(unknown)} (layers: {', '.join(self.names)})"
            )
        whole = self.geometry
        try:
            if geometry is None and bbox is not None:
                geometry = bbox_geometry(whole, bbox)
            geometry = geometry or whole
            check_read_size(geometry, max_cells, self._what())
        except CostMapError as e:
            raise CostMapError(f"{self.path}: {e}") from None
        out = self._empty(geometry, names)
        for t in self.tiles:
            if intersection(t.geometry, geometry) is not None:
                paste(out, t.geometry, self._load(t, names), geometry)
        return CostMap(geometry, out, dict(self.meta))

    def _what(self) -> str:
        T = self.tile_cells
        return f"{len(self.tiles)} stored tiles of {T} x {T}"

    @property
    def block_sparse(self) -> bool:
        """Whether the map was made block-sparse (:func:`save_block_costmap`)."""
        return bool(self.index.get("made", {}).get("block_sparse", False))

    def known_tiles(self) -> list[Tile]:
        """The stored tiles with a known cell (every stored tile when the index does not say)."""
        return [t for t in self.tiles if t.known is not None]

    def known_region(self, margin_cells: int = 0, tiles: Sequence[Tile] | None = None) -> GridGeometry | None:
        """The rectangle of the known cells of ``tiles`` (default every tile), grown by
        ``margin_cells`` and clipped to the map; None when no cell is known."""
        ks = [t.known for t in (self.known_tiles() if tiles is None else tiles) if t.known is not None]
        if not ks:
            return None
        g = ks[0]
        for k in ks[1:]:
            g = g.union(k)
        m = int(margin_cells)
        grown = GridGeometry(
            g.resolution, (g.index0[0] - m, g.index0[1] - m), (g.ny + 2 * m, g.nx + 2 * m), g.frame
        )
        return intersection(grown, self.geometry)

    def groups(self) -> list[list[Tile]]:
        """The tiles with known cells in groups of touching tiles (8-neighbours), the group with
        the most known area first: the separate parts of a block-sparse map."""
        tiles = self.known_tiles()
        at = {(t.tx, t.ty): i for i, t in enumerate(tiles)}
        parent = list(range(len(tiles)))

        def root(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for (tx, ty), i in at.items():
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    j = at.get((tx + dx, ty + dy))
                    if j is not None:
                        parent[root(i)] = root(j)
        out: dict[int, list[Tile]] = {}
        for i, t in enumerate(tiles):
            out.setdefault(root(i), []).append(t)
        return sorted(out.values(), key=lambda g: -sum(t.known.size for t in g if t.known is not None))

    def overview(
        self, layer: str, max_cells: int = 1_000_000, geometry: GridGeometry | None = None
    ) -> CostMap:
        """One layer of ``geometry`` (default the whole map) as the mean of each ``k x k`` block
        of cells (NaN ignored) on the lattice of ``k`` times the resolution, ``k`` the smallest
        step that keeps it within ``max_cells``: a picture of a map too large to draw cell by cell
        (k = 1 reads the layer as it is)."""
        if layer not in self.names:
            raise CostMapError(f"{self.path}: no layer {layer} (layers: {', '.join(self.names)})")
        g = geometry or self.geometry
        k = max(1, math.ceil(math.sqrt(g.size / max(1, int(max_cells)))))
        if k == 1:
            return self.read(layers=[layer], geometry=g)
        kx0, ky0 = g.index0[0] // k, g.index0[1] // k
        kx1 = (g.index0[0] + g.nx - 1) // k
        ky1 = (g.index0[1] + g.ny - 1) // k
        og = GridGeometry.from_keys(kx0, ky0, kx1, ky1, g.resolution * k, g.frame)
        s = np.zeros(og.size)
        n = np.zeros(og.size)
        for t in self.tiles:  # cells of tiles not stored (no points) are unknown: not counted
            part = intersection(t.geometry, g)
            if part is None:
                continue
            a = self._load(t, [layer])[layer][t.geometry.slices_of(part)].astype(np.float64)
            kx, ky = part.keys()
            lin = (ky // k - ky0) * og.nx + (kx // k - kx0)
            ok = np.isfinite(a)
            s += np.bincount(lin[ok], weights=a[ok], minlength=og.size)
            n += np.bincount(lin[ok], minlength=og.size)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(n > 0, s / np.maximum(n, 1.0), np.nan).reshape(og.shape)
        meta = dict(self.meta, overview_step=k)
        return CostMap(og, {layer: mean.astype(np.float32)}, meta)


def write_tiles_ply(tm: TiledCostMap, path: str | os.PathLike, layer: str = "v_pc") -> Path:
    """The coloured cell mesh of every tile with a known cell as one binary PLY (atomic): the
    :func:`~roughsense.io.costmap_ply.cell_mesh` of each tile on one colour scale, concatenated."""
    from roughsense.core.layers import SCORE_LAYERS
    from roughsense.io.atomic import atomic_path
    from roughsense.io.costmap_ply import CellMesh, cell_mesh, ply_bytes

    tiles = tm.known_tiles()
    if not tiles:
        raise CostMapError(f"{tm.path}: no tile has a known cell to draw")
    names = [n for n in dict.fromkeys((layer, "z")) if n in tm.names]
    parts = [tm.read(geometry=t.geometry, layers=names) for t in tiles]
    lo, hi = 0.0, 1.0
    if layer not in SCORE_LAYERS:
        known = [c[layer][np.isfinite(c[layer])] for c in parts]
        known = [k for k in known if k.size]
        if known:
            lo, hi = float(min(k.min() for k in known)), float(max(k.max() for k in known))
    meshes, nv = [], 0
    for c in parts:
        try:
            m = cell_mesh(c, layer, vmin=lo, vmax=hi)
        except CostMapError:  # a tile without a cell with a height
            continue
        meshes.append(CellMesh(m.vertices, m.normals, m.colors, m.triangles + nv))
        nv += len(m.vertices)
    if not meshes:
        raise CostMapError(f"{tm.path}: no cell with a height and a '{layer}' value to draw")
    mesh = CellMesh(*(np.concatenate([m[i] for m in meshes]) for i in range(len(meshes[0]))))
    p = Path(path)
    with atomic_path(p) as tmp, open(tmp, "wb") as fh:
        for part in ply_bytes(mesh):
            fh.write(part)
    return p


def _tile(folder: Path, t: dict) -> Tile:
    g = GridGeometry.from_dict(t["geometry"])
    k = t.get("known", t["geometry"])  # an index written before tiles said what they hold: all of it
    known = None if k is None else GridGeometry.from_dict(k)
    pts = t.get("points")
    return Tile(int(t["tx"]), int(t["ty"]), folder / t["file"], g, known, None if pts is None else int(pts))


def load_tiled_costmap(
    path: str | os.PathLike,
    bbox: tuple[float, float, float, float] | None = None,
    layers: Sequence[str] | None = None,
    max_cells: int = MAX_LOAD_CELLS,
) -> CostMap:
    """The cost map of a tiles folder: the region ``bbox`` [m], or (no ``bbox``) the whole map;
    a block-sparse map, or one of more than ``max_cells`` cells, is read as the region of its
    known cells plus :data:`~roughsense.core.costmap.CROP_MARGIN_M` (a warning says what was left
    out: only cells without a value). A one-line CostMapError when even that is too large, naming
    the separate parts of the map."""
    tm = TiledCostMap(path)
    if bbox is not None or not (tm.block_sparse or tm.geometry.size > max_cells):
        return tm.read(bbox=bbox, layers=layers, max_cells=max_cells)
    g = tm.geometry
    margin = int(math.ceil(CROP_MARGIN_M / g.resolution - 1e-9))
    region = tm.known_region(margin)
    if region is None:
        raise CostMapError(f"{tm.path}: no tile holds a known cell (the map has no value to read)")
    if region.size > max_cells:
        parts = tm.groups()
        desc = "; ".join(_describe_part(tm, p) for p in parts[:3]) + (
            f"; {len(parts) - 3} more" if len(parts) > 3 else ""
        )
        x0, x1, y0, y1 = region.extent
        raise CostMapError(
            f"{tm.path}: the known cells of this {'block-sparse ' if tm.block_sparse else ''}map span "
            f"{region.nx} x {region.ny} = {float(region.size):.3g} cells ({x1 - x0:.0f} m x {y1 - y0:.0f} m), more than "
            f"{max_cells:.3g} to assemble into one grid; its {len(parts)} separate part(s): {desc}: map each part "
            "on its own (crop the cloud), or read a region with roughsense.io.costmap_tiles.load_tiled_costmap(path, bbox=...)"
        )
    if region != g:
        left = len(tm.tiles) - len(tm.known_tiles())
        warnings.warn(
            f"{tm.path}: {'block-sparse ' if tm.block_sparse else ''}map of {len(tm.tiles)} tiles in a "
            f"{g.nx} x {g.ny} grid: read the {region.nx} x {region.ny} cells around its known cells (+{CROP_MARGIN_M:g} m)"
            + (f"; {left} tile(s) without a known cell left out" if left else ""),
            stacklevel=2,
        )
    return tm.read(geometry=region, layers=layers, max_cells=max_cells)


def _describe_part(tm: TiledCostMap, part: Sequence[Tile]) -> str:
    r = tm.known_region(0, part)
    assert r is not None
    x0, x1, y0, y1 = r.extent
    return f"x {x0:.1f}..{x1:.1f} m, y {y0:.1f}..{y1:.1f} m ({len(part)} tile(s))"


__all__ = [
    "TILES_FORMAT",
    "TILES_VERSION",
    "INDEX",
    "Tile",
    "TiledCostMap",
    "is_tiled",
    "MAX_LOAD_CELLS",
    "load_tiled_costmap",
    "save_block_costmap",
    "tile_info",
    "write_tiles_ply",
    "tile_file",
    "tile_geometry",
    "tile_of_keys",
    "write_index",
    "write_tile",
]
