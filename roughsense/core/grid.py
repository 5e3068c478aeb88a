"""Grid geometry: resolution, origin, shape, frame; world <-> cell. No point storage.

All grids of one resolution share one lattice: cell ``(kx, ky)`` covers
``[kx * res, (kx + 1) * res) x [ky * res, (ky + 1) * res)`` in the map frame. A grid is a
rectangle of that lattice: its first cell ``index0 = (kx0, ky0)`` and ``shape = (ny, nx)``; arrays
are indexed ``[row = y, col = x]``. Because every grid sits on the same lattice, a local window
and the global map line up exactly, and merging is a slice copy. Keys are integers computed in
float64, so UTM-sized coordinates (x ~ 5e5, y ~ 5e6) lose nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roughsense.errors import ConfigError


def cell_keys(x: np.ndarray, y: np.ndarray, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """Integer lattice keys ``(kx, ky)`` [int64] of world coordinates [m]."""
    kx = np.floor(np.asarray(x, dtype=np.float64) / resolution).astype(np.int64)
    ky = np.floor(np.asarray(y, dtype=np.float64) / resolution).astype(np.int64)
    return kx, ky


def window_cells(window: float, resolution: float) -> int:
    """Half-width h [cells] of the local window: cells whose centre lies within window/2 of the
    rover's cell centre, i.e. a (2h+1) x (2h+1) square (h = 10 for 5 m at 0.25 m)."""
    return int(math.floor(window / (2.0 * resolution) + 1e-9))


@dataclass(frozen=True)
class GridGeometry:
    """A rectangle of the lattice: resolution [m], first cell keys, shape (ny, nx), frame id."""

    resolution: float
    index0: tuple[int, int]
    shape: tuple[int, int]
    frame: str = "map"

    def __post_init__(self):
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ConfigError(f"grid resolution = {self.resolution}: expected a finite number > 0 m")
        if self.shape[0] < 0 or self.shape[1] < 0:
            raise ConfigError(f"grid shape = {self.shape}: expected non-negative (ny, nx)")
        object.__setattr__(self, "index0", (int(self.index0[0]), int(self.index0[1])))
        object.__setattr__(self, "shape", (int(self.shape[0]), int(self.shape[1])))

    # -- construction -----------------------------------------------------------------------
    @classmethod
    def from_keys(
        cls, kx_min: int, ky_min: int, kx_max: int, ky_max: int, resolution: float, frame: str = "map"
    ) -> GridGeometry:
        """The grid spanning keys [kx_min, kx_max] x [ky_min, ky_max] (inclusive)."""
        return cls(resolution, (kx_min, ky_min), (ky_max - ky_min + 1, kx_max - kx_min + 1), frame)

    @classmethod
    def from_points(cls, points: np.ndarray, resolution: float, frame: str = "map") -> GridGeometry:
        """The smallest grid that holds every point's (x, y)."""
        kx, ky = cell_keys(points[:, 0], points[:, 1], resolution)
        return cls.from_keys(int(kx.min()), int(ky.min()), int(kx.max()), int(ky.max()), resolution, frame)

    @classmethod
    def window_around(
        cls, x: float, y: float, resolution: float, window: float, frame: str = "map"
    ) -> GridGeometry:
        """The local window centred on the cell holding (x, y): (2h+1)^2 cells, h = window_cells()."""
        h = window_cells(window, resolution)
        kxa, kya = cell_keys(np.array([x]), np.array([y]), resolution)
        kx, ky = int(kxa[0]), int(kya[0])
        return cls.from_keys(kx - h, ky - h, kx + h, ky + h, resolution, frame)

    # -- properties -------------------------------------------------------------------------
    @property
    def origin(self) -> tuple[float, float]:
        """World (x, y) [m] of the lower-left corner of the first cell."""
        return (self.index0[0] * self.resolution, self.index0[1] * self.resolution)

    @property
    def ny(self) -> int:
        return self.shape[0]

    @property
    def nx(self) -> int:
        return self.shape[1]

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) [m], for matplotlib's ``extent``."""
        x0, y0 = self.origin
        return (x0, x0 + self.nx * self.resolution, y0, y0 + self.ny * self.resolution)

    def keys(self) -> tuple[np.ndarray, np.ndarray]:
        """Lattice keys (kx, ky) of every cell, each shaped (ny, nx)."""
        kx = self.index0[0] + np.arange(self.nx, dtype=np.int64)
        ky = self.index0[1] + np.arange(self.ny, dtype=np.int64)
        return np.meshgrid(kx, ky)

    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) [m] of every cell centre, each shaped (ny, nx)."""
        kx, ky = self.keys()
        return (kx + 0.5) * self.resolution, (ky + 0.5) * self.resolution

    # -- lookups ----------------------------------------------------------------------------
    def index_of(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) of world points; may lie outside the grid (see ``inside``)."""
        kx, ky = cell_keys(np.asarray(x), np.asarray(y), self.resolution)
        return ky - self.index0[1], kx - self.index0[0]

    def inside(self, row, col) -> np.ndarray:
        row, col = np.asarray(row), np.asarray(col)
        return (row >= 0) & (row < self.ny) & (col >= 0) & (col < self.nx)

    def union(self, other: GridGeometry) -> GridGeometry:
        """The smallest grid holding both (same resolution)."""
        self._same_lattice(other)
        if self.size == 0:
            return other
        kx0 = min(self.index0[0], other.index0[0])
        ky0 = min(self.index0[1], other.index0[1])
        kx1 = max(self.index0[0] + self.nx, other.index0[0] + other.nx) - 1
        ky1 = max(self.index0[1] + self.ny, other.index0[1] + other.ny) - 1
        return GridGeometry.from_keys(kx0, ky0, kx1, ky1, self.resolution, self.frame)

    def contains_grid(self, other: GridGeometry) -> bool:
        return (
            other.index0[0] >= self.index0[0]
            and other.index0[1] >= self.index0[1]
            and other.index0[0] + other.nx <= self.index0[0] + self.nx
            and other.index0[1] + other.ny <= self.index0[1] + self.ny
        )

    def slices_of(self, other: GridGeometry) -> tuple[slice, slice]:
        """(rows, cols) slices of this grid's arrays covered by ``other`` (must be contained)."""
        self._same_lattice(other)
        if not self.contains_grid(other):
            raise ValueError(f"grid {other} is not inside {self}")
        r0 = other.index0[1] - self.index0[1]
        c0 = other.index0[0] - self.index0[0]
        return slice(r0, r0 + other.ny), slice(c0, c0 + other.nx)

    def _same_lattice(self, other: GridGeometry) -> None:
        if not math.isclose(self.resolution, other.resolution, rel_tol=1e-12):
            raise ValueError(f"grids of different resolution: {self.resolution} m and {other.resolution} m")

    def to_dict(self) -> dict:
        return {
            "resolution": self.resolution,
            "index0": list(self.index0),
            "shape": list(self.shape),
            "frame": self.frame,
            "origin": list(self.origin),
        }

    @classmethod
    def from_dict(cls, d: dict) -> GridGeometry:
        return cls(float(d["resolution"]), tuple(d["index0"]), tuple(d["shape"]), str(d.get("frame", "map")))
