"""Block-sparse whole maps: the cells of a cloud whose bounding rectangle is too large for one
dense grid (a few far points, a map with distant parts), held as square blocks of the lattice that
hold points, so memory follows the occupied cells and never the rectangle.

Block ``(bx, by)`` of edge ``B`` cells holds the lattice keys ``bx * B <= kx < (bx + 1) * B`` and
``by * B <= ky < (by + 1) * B`` that lie inside the map's rectangle (the tiles of
:mod:`roughsense.io.costmap_tiles`, which stores a :class:`BlockCostMap` as one file per block).
``B`` is a multiple of ``grid.coarse_factor``, so a coarse fill cell never straddles two blocks,
and each cell is fitted from exactly the points (in the same order) the dense map fits it from:
the values are the dense map's, bit for bit. ``B`` is the largest of 256, 128, ... (down to the
coarse factor) whose blocks hold at most ``max(SPARSE_FLOOR_CELLS, 16 x occupied cells)`` cells:
scattered points get small blocks, a compact map 256 x 256 ones.

    >>> bcm = compute_block_roughness(points, cfg)   # when cells.dense_fits(...) is False
    >>> bcm.n_blocks, bcm.stored_cells, bcm.geometry  # blocks, cells held, the whole rectangle
    >>> cm = bcm.read(bbox=(x0, y0, x1, y1))          # a dense CostMap of a region
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from roughsense.config import Config
from roughsense.core.cells import SPARSE_FLOOR_CELLS
from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry, cell_keys
from roughsense.errors import CostMapError, PointCloudError

#: the largest block edge [cells] (64 m at 0.25 m)
MAX_BLOCK_CELLS = 256
#: the block edge is chosen so blocks hold at most this many times the occupied cells (or the floor)
BLOCK_CELLS_PER_OCCUPIED = 16
#: most cells a region read from a block-sparse map may have (4 bytes a cell and layer: 11 layers, 176 MB)
MAX_READ_CELLS = 4_000_000
#: stored float32 layers of a whole-map cell: 11 x 4 bytes
LAYER_BYTES_PER_CELL = 44


def block_geometry(bx: int, by: int, block_cells: int, whole: GridGeometry) -> GridGeometry | None:
    """The cells of block ``(bx, by)`` inside ``whole`` (None if they do not meet)."""
    kx0 = max(bx * block_cells, whole.index0[0])
    ky0 = max(by * block_cells, whole.index0[1])
    kx1 = min((bx + 1) * block_cells, whole.index0[0] + whole.nx) - 1
    ky1 = min((by + 1) * block_cells, whole.index0[1] + whole.ny) - 1
    if kx1 < kx0 or ky1 < ky0:
        return None
    return GridGeometry.from_keys(kx0, ky0, kx1, ky1, whole.resolution, whole.frame)


def intersection(a: GridGeometry, b: GridGeometry) -> GridGeometry | None:
    """The cells two grids of one lattice share (None if none)."""
    kx0 = max(a.index0[0], b.index0[0])
    ky0 = max(a.index0[1], b.index0[1])
    kx1 = min(a.index0[0] + a.nx, b.index0[0] + b.nx) - 1
    ky1 = min(a.index0[1] + a.ny, b.index0[1] + b.ny) - 1
    if kx1 < kx0 or ky1 < ky0:
        return None
    return GridGeometry.from_keys(kx0, ky0, kx1, ky1, a.resolution, a.frame)


def pair_ids(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integer ids of the pairs ``(a[i], b[i])`` ordered by ``(b, a)`` (row-major for
    ``(kx, ky)``): ``(ids, a_of_id, b_of_id)``, ids in ``[0, number of distinct pairs)``. One
    int64 key where the pairs' rectangle fits in 62 bits, else a sort of the pairs."""
    if a.size == 0:
        e = np.empty(0, np.int64)
        return e, e, e
    a0, b0 = int(a.min()), int(b.min())
    w, h = int(a.max()) - a0 + 1, int(b.max()) - b0 + 1
    if w * h < 2**62:
        uniq, ids = np.unique((b - b0) * w + (a - a0), return_inverse=True)
        return ids.ravel(), uniq % w + a0, uniq // w + b0
    pairs, ids = np.unique(np.stack([b, a], axis=1), axis=0, return_inverse=True)
    return ids.ravel(), pairs[:, 1], pairs[:, 0]


def occupied_cells(kx: np.ndarray, ky: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Keys ``(kx, ky)`` of the distinct cells of the points (row-major order)."""
    _, ux, uy = pair_ids(kx, ky)
    return ux, uy


def block_edge(ukx: np.ndarray, uky: np.ndarray, coarse: int, max_edge: int = MAX_BLOCK_CELLS) -> int:
    """The block edge [cells] for the occupied cells ``(ukx, uky)``: the largest multiple of
    ``coarse`` in ``max_edge``, ``max_edge / 2``, ... whose blocks hold at most
    ``max(SPARSE_FLOOR_CELLS, BLOCK_CELLS_PER_OCCUPIED * occupied)`` cells (else ``coarse``)."""
    budget = max(SPARSE_FLOOR_CELLS, BLOCK_CELLS_PER_OCCUPIED * int(ukx.size))
    e = coarse * max(1, math.ceil(max_edge / coarse))
    while e > coarse:
        _, bx, _ = pair_ids(np.floor_divide(ukx, e), np.floor_divide(uky, e))
        if bx.size * e * e <= budget:
            return e
        e = coarse * max(1, math.ceil(e / 2 / coarse))
    return coarse


def empty_cell_values(cfg: Config) -> dict[str, float]:
    """The layer values of a cell without points (the cells of no block)."""
    from roughsense.core.kernels.planefit import empty_fits
    from roughsense.core.layers import Status
    from roughsense.core.roughness import CellFits, assemble_result

    fits = CellFits(*empty_fits(1))
    fits.status[:] = Status.EMPTY
    g = GridGeometry(cfg.grid.resolution, (0, 0), (1, 1), cfg.grid.frame)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rough = assemble_result(g, fits, np.zeros(1, bool), cfg)
    return {k: float(v[0, 0]) for k, v in rough.layers().items()}


#: status counts of a whole map, summed over blocks (the cells of no block are empty)
STAT_KEYS = ("cells", "known", "ok", "filled", "empty", "sparse", "degenerate")


@dataclass
class BlockCostMap:
    """A whole-map cost map as the blocks of the lattice that hold points.

    ``geometry`` is the rectangle of every point (the dense map's grid; nothing is allocated for
    it), ``blocks`` the cost map of each block's cells inside it (same layers), ``fill`` the layer
    values of every cell outside the blocks (no points: unknown, status empty)."""

    geometry: GridGeometry
    block_cells: int
    blocks: dict[tuple[int, int], CostMap]
    fill: dict[str, float]
    meta: dict = field(default_factory=dict)
    points: dict[tuple[int, int], int] = field(default_factory=dict)  #: points per block

    sparse = True

    @property
    def names(self) -> list[str]:
        return list(self.fill)

    @property
    def n_blocks(self) -> int:
        return len(self.blocks)

    @property
    def stored_cells(self) -> int:
        """Cells held (the blocks' cells): what memory and the files follow."""
        return int(sum(b.geometry.size for b in self.blocks.values()))

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for b in self.blocks.values() for a in b.layers.values()))

    def __getitem__(self, name: str):
        raise CostMapError(
            f"a block-sparse cost map ({self.n_blocks} blocks of {self.block_cells} x {self.block_cells} cells in "
            f"a {self.geometry.nx} x {self.geometry.ny} grid) has no dense layer '{name}': read a region "
            "(.read(bbox=...)) or use .blocks"
        )

    def summary(self, layer: str = "v_pc") -> dict:
        """Like :meth:`CostMap.summary` over the whole rectangle, plus the blocks held."""
        vals = [b[layer][np.isfinite(b[layer])] for b in self.blocks.values()]
        k = np.concatenate(vals) if vals else np.empty(0, np.float32)
        out = {"layer": layer, "cells": int(self.geometry.size), "known": int(k.size)}
        if k.size:
            out.update(min=float(k.min()), median=float(np.median(k)), max=float(k.max()))
        out.update(blocks=self.n_blocks, block_cells=self.block_cells, stored_cells=self.stored_cells)
        return out

    def known_blocks(self, layer: str = "v_pc") -> list[tuple[int, int]]:
        """The blocks with at least one known cell of ``layer``."""
        return [k for k, b in self.blocks.items() if layer in b and np.isfinite(b[layer]).any()]

    def read(
        self,
        geometry: GridGeometry | None = None,
        bbox: tuple[float, float, float, float] | None = None,
        layers: Sequence[str] | None = None,
        max_cells: int = MAX_READ_CELLS,
    ) -> CostMap:
        """A dense :class:`CostMap` of ``geometry`` or of the cells meeting ``bbox = (xmin, ymin,
        xmax, ymax)`` [m] (default: the whole rectangle), at most ``max_cells`` cells."""
        names = list(layers) if layers is not None else self.names
        if geometry is None:
            geometry = self.geometry if bbox is None else bbox_geometry(self.geometry, bbox)
        check_read_size(
            geometry, max_cells, f"{self.n_blocks} blocks of {self.block_cells} x {self.block_cells}"
        )
        out = {n: np.full(geometry.shape, self.fill.get(n, np.nan), np.float32) for n in names}
        for b in self.blocks.values():
            paste(out, b.geometry, b.layers, geometry)
        return CostMap(geometry, out, dict(self.meta))


def bbox_geometry(whole: GridGeometry, bbox: tuple[float, float, float, float]) -> GridGeometry:
    """The cells of ``whole`` meeting ``bbox = (xmin, ymin, xmax, ymax)`` [m]."""
    r = whole.resolution
    x0, y0, x1, y1 = (float(v) for v in bbox)
    kx0 = max(int(math.floor(min(x0, x1) / r)), whole.index0[0])
    ky0 = max(int(math.floor(min(y0, y1) / r)), whole.index0[1])
    kx1 = min(int(math.floor(max(x0, x1) / r)), whole.index0[0] + whole.nx - 1)
    ky1 = min(int(math.floor(max(y0, y1) / r)), whole.index0[1] + whole.ny - 1)
    if kx1 < kx0 or ky1 < ky0:
        raise CostMapError(f"the region {bbox} does not meet the map ({whole.extent})")
    return GridGeometry.from_keys(kx0, ky0, kx1, ky1, r, whole.frame)


def check_read_size(geometry: GridGeometry, max_cells: int, what: str) -> None:
    """Refuse (CostMapError, with the size) a dense read of more than ``max_cells`` cells."""
    if geometry.size > max_cells:
        x0, x1, y0, y1 = geometry.extent
        raise CostMapError(
            f"a dense grid of {geometry.nx} x {geometry.ny} = {float(geometry.size):.3g} cells "
            f"({x1 - x0:.0f} m x {y1 - y0:.0f} m, ~{geometry.size * LAYER_BYTES_PER_CELL / 1e9:.3g} GB) is more "
            f"than {max_cells:.3g} cells: the map is block-sparse ({what} cells); read a smaller region"
        )


def paste(out: dict[str, np.ndarray], src_geometry: GridGeometry, src: dict, geometry: GridGeometry) -> None:
    """Copy the cells of ``src`` (layers over ``src_geometry``) that lie in ``geometry`` into ``out``."""
    part = intersection(src_geometry, geometry)
    if part is None:
        return
    s, d = src_geometry.slices_of(part), geometry.slices_of(part)
    for n, a in out.items():
        a[d] = src[n][s]


def compute_block_roughness(
    points: np.ndarray,
    cfg: Config | None = None,
    engine: str | None = None,
    progress: Callable[[int], object] | None = None,
    block_cells: int | None = None,
) -> BlockCostMap:
    """The whole-map roughness of ``points`` (finite (n, 3) [m]) as a :class:`BlockCostMap`: the
    points sorted by block (stable: file order within a block), each block fitted by
    :func:`~roughsense.core.roughness.compute_roughness` on its cells inside the rectangle of every
    point. ``block_cells``: the block edge (default :func:`block_edge`); ``progress``: called with
    the points of each block fitted."""
    from roughsense.core.roughness import compute_roughness

    cfg = cfg or Config()
    g = cfg.grid
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
        raise PointCloudError(f"points must be a non-empty (n, 3) array, got {pts.shape}")
    if not np.isfinite(pts).all():
        raise PointCloudError("points have a NaN or infinite coordinate: expected finite x, y, z [m]")
    kx, ky = cell_keys(pts[:, 0], pts[:, 1], g.resolution)
    whole = GridGeometry.from_keys(
        int(kx.min()), int(ky.min()), int(kx.max()), int(ky.max()), g.resolution, g.frame
    )
    f = int(g.coarse_factor) if g.fill_from_coarse else 1
    if block_cells is None:
        block_cells = block_edge(*occupied_cells(kx, ky), f)
    elif block_cells < 1 or block_cells % f:
        raise PointCloudError(f"block_cells = {block_cells}: expected a multiple of the coarse factor {f}")
    B = int(block_cells)
    bid, bxs, bys = pair_ids(np.floor_divide(kx, B), np.floor_divide(ky, B))
    del kx, ky
    order = np.argsort(bid, kind="stable")  # by block, file order within a block
    cuts = np.searchsorted(bid[order], np.arange(bxs.size + 1))
    del bid
    blocks: dict[tuple[int, int], CostMap] = {}
    npts: dict[tuple[int, int], int] = {}
    stats = dict.fromkeys(STAT_KEYS, 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # degenerate cells: counted, said once below
        for i in range(bxs.size):
            key = (int(bxs[i]), int(bys[i]))
            geo = block_geometry(key[0], key[1], B, whole)
            assert geo is not None  # a block with points meets the rectangle of every point
            sel = pts[order[cuts[i] : cuts[i + 1]]]
            rough = compute_roughness(sel, cfg, geometry=geo, engine=engine)
            blocks[key] = rough.to_costmap()
            npts[key] = int(sel.shape[0])
            for k in STAT_KEYS:
                stats[k] += int(rough.stats[k])
            if progress is not None:
                progress(int(sel.shape[0]))
    stats["empty"] += whole.size - stats["cells"]
    stats["cells"] = whole.size
    if stats["degenerate"]:
        warnings.warn(
            f"{stats['degenerate']} cell(s) are degenerate (their points do not span a plane, e.g. "
            f"collinear): left unknown",
            stacklevel=2,
        )
    meta = dict(stats, block_sparse=True, blocks=len(blocks), block_cells=B)
    return BlockCostMap(whole, B, blocks, empty_cell_values(cfg), meta, npts)


__all__ = [
    "BLOCK_CELLS_PER_OCCUPIED",
    "MAX_BLOCK_CELLS",
    "MAX_READ_CELLS",
    "BlockCostMap",
    "bbox_geometry",
    "block_edge",
    "block_geometry",
    "check_read_size",
    "compute_block_roughness",
    "empty_cell_values",
    "intersection",
    "occupied_cells",
    "pair_ids",
    "paste",
]
