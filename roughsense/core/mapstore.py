"""The online global cost map when one dense grid over the driven rectangle would be too large:
square blocks of the lattice, allocated only where the rover's windows went (a long diagonal
drive costs the cells along it, not the rectangle).

The estimator keeps a dense *working tile* (a :class:`~roughsense.core.costmap.CostMap` of the
2 x 2 blocks around the rover) on which every per-update operation runs exactly as on the dense
map, and swaps it with the store when the rover leaves it; the whole map is read as a
:class:`~roughsense.core.blocks.BlockCostMap` (same layers, the cells of no block unknown).

    >>> store = BlockStore.from_costmap(dense_map, block_cells=32)
    >>> tile = store.read(store.tile_around(kx, ky, reach))     # dense CostMap, a copy
    >>> ...                                                     # work on the tile
    >>> store.write(tile)                                       # every cell of the tile
    >>> bcm = store.to_block_costmap()
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from roughsense.core.blocks import BlockCostMap, intersection
from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry


def block_edge_for(reach: int, floor: int = 32) -> int:
    """The block edge [cells] of a store whose 2 x 2 tile holds every cell within ``reach`` of
    the rover: a power of two >= 2 reach + 1 (and >= ``floor``)."""
    e = floor
    while e < 2 * reach + 1:
        e *= 2
    return e


@dataclass
class BlockStore:
    """Layers (float32, NaN = unknown) in ``block_cells`` x ``block_cells`` blocks keyed by
    ``(bx, by)`` (block ``(bx, by)`` holds the keys ``bx B <= kx < (bx + 1) B``, likewise ky)."""

    resolution: float
    block_cells: int
    names: list[str]
    frame: str = "map"
    blocks: dict[tuple[int, int], dict[str, np.ndarray]] = field(default_factory=dict)

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def from_costmap(cls, cm: CostMap, block_cells: int) -> BlockStore:
        """The blocks of ``cm`` that hold a value (in any layer)."""
        g = cm.geometry
        store = cls(g.resolution, int(block_cells), list(cm.names), g.frame)
        if g.size:
            known = np.zeros(g.shape, bool)
            for a in cm.layers.values():
                known |= np.isfinite(a)
            B = store.block_cells
            for by in range(g.index0[1] // B, (g.index0[1] + g.ny - 1) // B + 1):
                for bx in range(g.index0[0] // B, (g.index0[0] + g.nx - 1) // B + 1):
                    part = intersection(store.block_geometry(bx, by), g)
                    if part is not None and known[g.slices_of(part)].any():
                        store._paste(cm, part)
        return store

    def block_geometry(self, bx: int, by: int) -> GridGeometry:
        B = self.block_cells
        return GridGeometry(self.resolution, (bx * B, by * B), (B, B), self.frame)

    def tile_around(self, kx: int, ky: int, reach: int) -> GridGeometry:
        """The 2 x 2 blocks holding every cell within ``reach`` of ``(kx, ky)`` (``2 reach + 1
        <= block_cells``)."""
        B = self.block_cells
        bx, by = (kx - reach) // B, (ky - reach) // B
        return GridGeometry(self.resolution, (bx * B, by * B), (2 * B, 2 * B), self.frame)

    # -- reading and writing ---------------------------------------------------------------
    def read(self, geometry: GridGeometry) -> CostMap:
        """A dense copy of the cells of ``geometry`` (NaN where no block holds them)."""
        out = {n: np.full(geometry.shape, np.nan, np.float32) for n in self.names}
        B = self.block_cells
        k0x, k0y = geometry.index0
        for by in range(k0y // B, (k0y + geometry.ny - 1) // B + 1):
            for bx in range(k0x // B, (k0x + geometry.nx - 1) // B + 1):
                blk = self.blocks.get((bx, by))
                if blk is None:
                    continue
                bg = self.block_geometry(bx, by)
                part = intersection(bg, geometry)
                if part is None:
                    continue
                s, d = bg.slices_of(part), geometry.slices_of(part)
                for n, a in out.items():
                    a[d] = blk[n][s]
        return CostMap(geometry, out)

    def write(self, cm: CostMap) -> None:
        """Every cell of ``cm`` into the blocks (a block is created where ``cm`` has a value)."""
        g = cm.geometry
        if not g.size:
            return
        for n in cm.names:
            if n not in self.names:
                self.names.append(n)
                for blk in self.blocks.values():
                    blk[n] = np.full((self.block_cells, self.block_cells), np.nan, np.float32)
        B = self.block_cells
        for by in range(g.index0[1] // B, (g.index0[1] + g.ny - 1) // B + 1):
            for bx in range(g.index0[0] // B, (g.index0[0] + g.nx - 1) // B + 1):
                part = intersection(self.block_geometry(bx, by), g)
                if part is None:
                    continue
                if (bx, by) not in self.blocks:
                    s = g.slices_of(part)
                    if not any(np.isfinite(a[s]).any() for a in cm.layers.values()):
                        continue  # nothing known there: no block
                self._paste(cm, part)

    def _paste(self, cm: CostMap, part: GridGeometry) -> None:
        B = self.block_cells
        bx, by = part.index0[0] // B, part.index0[1] // B
        blk = self.blocks.get((bx, by))
        if blk is None:
            blk = {n: np.full((B, B), np.nan, np.float32) for n in self.names}
            self.blocks[(bx, by)] = blk
        s, d = cm.geometry.slices_of(part), self.block_geometry(bx, by).slices_of(part)
        for n, a in cm.layers.items():
            blk[n][d] = a[s]

    # -- whole map -------------------------------------------------------------------------
    @property
    def stored_cells(self) -> int:
        return len(self.blocks) * self.block_cells**2

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for b in self.blocks.values() for a in b.values()))

    def geometry(self) -> GridGeometry:
        """The rectangle of every block (nothing is allocated for it)."""
        if not self.blocks:
            return GridGeometry(self.resolution, (0, 0), (0, 0), self.frame)
        bx = [k[0] for k in self.blocks]
        by = [k[1] for k in self.blocks]
        B = self.block_cells
        return GridGeometry.from_keys(
            min(bx) * B,
            min(by) * B,
            (max(bx) + 1) * B - 1,
            (max(by) + 1) * B - 1,
            self.resolution,
            self.frame,
        )

    def to_block_costmap(self, meta: dict | None = None) -> BlockCostMap:
        """The blocks as a :class:`BlockCostMap` (the arrays shared, not copied)."""
        whole = self.geometry()
        blocks = {
            k: CostMap(self.block_geometry(*k), dict(layers)) for k, layers in sorted(self.blocks.items())
        }
        m = {"block_sparse": True, "blocks": len(blocks), "block_cells": self.block_cells, **(meta or {})}
        return BlockCostMap(whole, self.block_cells, blocks, dict.fromkeys(self.names, np.nan), m)


__all__ = ["BlockStore", "block_edge_for"]
