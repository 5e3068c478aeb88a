"""Points organised by grid cell (CSR layout), so that any set of cells is reached without
scanning the cloud.

``CellCloud(points, resolution)`` sorts the points by lattice cell with a stable counting sort
(O(N + cells), one compiled pass to find the bounding rectangle of cells, two to sort). ``ranges(geometry)`` gives the
point ranges of the cells of any grid of the same lattice (a local window, the whole map, or a
coarser fill grid), which is what the roughness engines consume.
"""

from __future__ import annotations

import numpy as np

from roughsense.core.grid import GridGeometry
from roughsense.core.kernels.binning import (
    MAX_COORD,
    bin_points,
    bin_points_src,
    common_prefix,
    key_bounds,
    rebin_prefix,
)
from roughsense.core.kernels.hashing import cell_signatures, cell_signatures_update
from roughsense.errors import PointCloudError

#: The dense grid of a cloud (its bounding rectangle of cells) is refused beyond
#: ``MAX_DENSE_CELLS``, or beyond ``SPARSE_FLOOR_CELLS`` when it has more than
#: ``MAX_CELLS_PER_POINT`` cells per point (a few far points, a bit-flipped coordinate): memory
#: follows the rectangle, ~``BYTES_PER_CELL`` per cell over the whole-map path.
MAX_DENSE_CELLS = 25_000_000
SPARSE_FLOOR_CELLS = 4_000_000
MAX_CELLS_PER_POINT = 100
BYTES_PER_CELL = 240


#: Largest |coordinate| [m] of a point on Earth in any map frame (UTM northings ~1e7 m, ECEF
#: ~6.4e6 m): beyond it a value is corrupt (e.g. a bit-flipped float), not a location.
MAX_COORD_M = MAX_COORD


#: A whole map (``roughsense map``) keeps one dense grid beyond ``SPARSE_FLOOR_CELLS`` only while it
#: has at most this many cells per point (a surveyed area, not a strip or distant parts: ~1 KB a
#: point); else it is made block-sparse, which gives the same values in memory that follows the
#: occupied cells.
MAP_CELLS_PER_POINT = 4


def dense_fits(geometry: GridGeometry, n_points: int, per_point: int = MAX_CELLS_PER_POINT) -> bool:
    """Whether the dense grid ``geometry`` of ``n_points`` points is within the budget above
    (``per_point`` cells a point beyond the floor; the whole-map path uses
    :data:`MAP_CELLS_PER_POINT` and is made block-sparse otherwise: :mod:`roughsense.core.blocks`)."""
    cells = geometry.size
    return cells <= SPARSE_FLOOR_CELLS or (cells <= MAX_DENSE_CELLS and cells <= per_point * n_points)


def implausible(pts: np.ndarray) -> np.ndarray:
    """Mask of the points with a coordinate beyond :data:`MAX_COORD_M` (or not finite)."""
    if all_plausible(pts):  # the usual case, from two reductions instead of a full-size temporary
        return np.zeros(pts.shape[0], bool)
    with np.errstate(invalid="ignore"):
        return ~(np.abs(pts) <= MAX_COORD_M).all(axis=1)


def all_plausible(pts: np.ndarray) -> bool:
    """No coordinate beyond :data:`MAX_COORD_M` and none non-finite (NaN propagates through
    min / max, so a NaN anywhere answers False)."""
    if pts.size == 0:
        return True
    lo, hi = float(pts.min()), float(pts.max())
    return -MAX_COORD_M <= lo and hi <= MAX_COORD_M


def check_dense_extent(geometry: GridGeometry, pts: np.ndarray) -> None:
    """Refuse (:class:`~roughsense.errors.PointCloudError`, with the estimate) a cloud whose dense
    grid would exceed the budget above, naming its extent and its farthest points."""
    cells, n = geometry.size, int(pts.shape[0])
    if dense_fits(geometry, n):
        return
    x0, x1, y0, y1 = geometry.extent
    mx, my = np.median(pts[:, 0]), np.median(pts[:, 1])
    far = float(np.max(np.hypot(pts[:, 0] - mx, pts[:, 1] - my)))
    raise PointCloudError(
        f"the {n} points span {x1 - x0:.0f} m x {y1 - y0:.0f} m: a grid of {geometry.ny}x{geometry.nx} = "
        f"{float(cells):.3g} cells at {geometry.resolution} m (~{float(cells) * BYTES_PER_CELL / 1e9:.3g} GB), "
        f"{cells / max(n, 1):.0f} cells per point; the farthest point is {far:.0f} m from the median "
        f"({mx:.1f}, {my:.1f}); refused (at most {MAX_DENSE_CELLS:.3g} cells, or {MAX_CELLS_PER_POINT} per point "
        f"beyond {SPARSE_FLOOR_CELLS:.3g}): crop the far points (in a run: a smaller bag.max_extent) or use a "
        "coarser grid.resolution (`roughsense map` maps such a cloud block-sparse; a run's local predictor needs "
        "one grid)"
    )


class CellCloud:
    """An accumulated map cloud binned by cell. ``points`` are float64 [m], sorted by cell."""

    def __init__(
        self,
        points: np.ndarray,
        resolution: float,
        frame: str = "map",
        geometry: GridGeometry | None = None,
        bounds: tuple | None = None,
        keep_src: bool = False,
    ):
        """``geometry``: the rectangle to bin over (it must hold every point: a tile of a
        :class:`BlockedCloud`), instead of the points' own (checked against the dense budget);
        ``bounds``: :func:`~roughsense.core.kernels.binning.key_bounds` of the points if known;
        ``keep_src``: keep :attr:`src` (what :meth:`rebinned` needs)."""
        pts = np.ascontiguousarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise PointCloudError(f"points must have shape (n, 3), got {pts.shape}")
        self.resolution = float(resolution)
        self.frame = frame
        self._sig: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        #: index in the input of each sorted point (int32; None unless ``keep_src``)
        self.src: np.ndarray | None = None
        if geometry is not None:
            self.geometry = geometry
            lin = np.empty(pts.shape[0], np.int32 if geometry.size < 2**31 - 1 else np.int64)
            k0x, k0y = geometry.index0
            self.points, self.starts = bin_points(
                pts, self.resolution, k0x, k0y, geometry.nx, geometry.ny, lin
            )
            return
        if pts.shape[0] == 0:
            self.geometry = GridGeometry(self.resolution, (0, 0), (0, 0), frame)
            self.points = pts
            self.starts = np.zeros(1, np.int64)
            return
        kx0, ky0, kx1, ky1, usable = bounds if bounds is not None else key_bounds(pts, self.resolution)
        if not usable:
            bad = int((~np.isfinite(pts).all(axis=1)).sum())
            if bad:
                raise PointCloudError(
                    f"{bad} of {pts.shape[0]} points have a NaN or infinite coordinate: "
                    "expected finite x, y, z [m] (drop them when reading the cloud)"
                )
            far = implausible(pts[:, :2])
            first = ", ".join(f"{v:.3g}" for v in pts[np.flatnonzero(far)[0]])
            raise PointCloudError(
                f"{int(far.sum())} of {pts.shape[0]} points have an x or y beyond ±{MAX_COORD_M:.0e} m (not a "
                f"location on Earth: a corrupt value, e.g. a bit-flipped float; the first: ({first})): drop them "
                "(roughsense map does)"
            )
        self.geometry = GridGeometry.from_keys(kx0, ky0, kx1, ky1, self.resolution, frame)
        check_dense_extent(self.geometry, pts)
        lin = np.empty(pts.shape[0], np.int32 if self.geometry.size < 2**31 - 1 else np.int64)
        if keep_src and pts.shape[0] < 2**31 - 1:
            self.points, self.starts, self.src = bin_points_src(
                pts, self.resolution, kx0, ky0, self.geometry.nx, self.geometry.ny, lin
            )
            return
        self.points, self.starts = bin_points(
            pts, self.resolution, kx0, ky0, self.geometry.nx, self.geometry.ny, lin
        )

    @classmethod
    def rebinned(cls, prev: CellCloud, prev_input: np.ndarray, points: np.ndarray) -> CellCloud | None:
        """The binning of ``points`` made from ``prev`` (the binning, with :attr:`src`, of
        ``prev_input``) when their first points are the same (a map that grew or changed in its
        last part, as a SLAM voxel map published in key order does): the cells those points fill
        are copied, only the rest is binned, and only the cells that changed are signed again.
        Bit for bit the binning (and signatures) of ``points`` from scratch; None (bin from
        scratch) when less than :data:`REBIN_MIN_SHARE` of the points are shared, or the cloud
        is not a dense run cloud (:func:`run_dense_fits`)."""
        pts = points
        if (
            prev.src is None
            or pts.dtype != np.float64
            or not pts.flags.c_contiguous
            or pts.ndim != 2
            or pts.shape[1] != 3
            or not 0 < pts.shape[0] < 2**31 - 1
        ):
            return None
        L = int(common_prefix(prev_input.view(np.uint64), pts.view(np.uint64)))
        if L < REBIN_MIN_SHARE * pts.shape[0]:
            return None
        res = prev.resolution
        b = key_bounds(pts, res)
        if not b[4]:
            return None
        geo = GridGeometry.from_keys(int(b[0]), int(b[1]), int(b[2]), int(b[3]), res, prev.frame)
        if not run_dense_fits(geo, int(pts.shape[0])):
            return None
        og, ng = prev.geometry, geo
        o = (og.index0[0], og.index0[1], og.nx, og.ny)
        n = (ng.index0[0], ng.index0[1], ng.nx, ng.ny)
        lin = np.empty(pts.shape[0] - L, np.int32 if ng.size < 2**31 - 1 else np.int64)
        sub = np.ascontiguousarray(pts[L:])
        out, starts, src, changed = rebin_prefix(prev.points, prev.starts, prev.src, o, L, sub, res, n, lin)
        self = cls.__new__(cls)
        self.resolution, self.frame, self.geometry = res, prev.frame, ng
        self.points, self.starts, self.src = out, starts, src
        self._sig = None
        if prev._sig is not None:
            sig, zlo, zhi = (_rebased(a, og, ng, fill) for a, fill in zip(prev._sig, (0, np.inf, -np.inf)))
            cell_signatures_update(out, starts, changed, sig, zlo, zhi)
            self._sig = (sig, zlo, zhi)
        return self

    def signatures(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per cell of ``self.geometry`` (flat, row-major): (signature uint64, zmin, zmax) [m].

        The signature hashes the cell's points in order and their count (0 = empty cell): a cell
        whose signature did not change between two clouds holds the same points. Computed once,
        on first use (one pass over the sorted points)."""
        if self._sig is None:
            self._sig = cell_signatures(self.points, self.starts)
        return self._sig

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def counts(self) -> np.ndarray:
        """Points per cell of ``self.geometry``, shape (ny, nx)."""
        return np.diff(self.starts).reshape(self.geometry.shape)

    def ranges(self, geometry: GridGeometry, factor: int = 1):
        """Point ranges of every cell of ``geometry`` (row-major), as kernel inputs.

        ``factor > 1`` treats ``geometry`` as a coarse grid whose cells hold ``factor x factor``
        cells of this cloud's lattice. Returns (rstart, rbeg, rend, kx, ky) where kx, ky are the
        lattice keys of ``geometry``'s cells.
        """
        gkx, gky = geometry.keys()
        return self.ranges_of(gkx.ravel(), gky.ravel(), factor)

    def ranges_of(self, gkx: np.ndarray, gky: np.ndarray, factor: int = 1):
        """:meth:`ranges` of the cells with lattice keys ``(gkx, gky)`` (flat int64) of the
        lattice ``factor`` times coarser: only those cells, wherever they lie."""
        C = gkx.shape[0]
        own = self.geometry
        if factor == 1:
            fx = gkx[:, None]
            fy = gky[:, None]
        else:
            off = np.arange(factor, dtype=np.int64)
            fx = (gkx[:, None, None] * factor + off[None, None, :]).repeat(factor, axis=1).reshape(C, -1)
            fy = (gky[:, None, None] * factor + off[None, :, None]).repeat(factor, axis=2).reshape(C, -1)
        col = fx - own.index0[0]
        row = fy - own.index0[1]
        ok = (col >= 0) & (col < own.nx) & (row >= 0) & (row < own.ny)
        lin = np.where(ok, row * own.nx + col, 0)
        beg = np.where(ok, self.starts[lin], 0)
        end = np.where(ok, self.starts[lin + 1], 0)
        per = fx.shape[1]
        rstart = np.arange(0, C * per + 1, per, dtype=np.int64)
        return rstart, beg.ravel().astype(np.int64), end.ravel().astype(np.int64), gkx, gky

    def points_in(self, geometry: GridGeometry) -> np.ndarray:
        """All points of the cells of ``geometry`` (copy)."""
        _, beg, end, _, _ = self.ranges(geometry)
        if beg.size == 0:
            return np.empty((0, 3))
        idx = np.concatenate([np.arange(b, e) for b, e in zip(beg, end) if e > b] or [np.empty(0, np.int64)])
        return self.points[idx]


#: :meth:`CellCloud.rebinned` reuses the previous binning when at least this share of the points
#: lead both clouds unchanged
REBIN_MIN_SHARE = 0.25
#: ... and the cloud has at most this many points (the previous cloud and its input are held
#: while the new one is binned: ~52 bytes a point more at the peak, 104 MB here; above, the
#: previous map is freed first and the new one binned whole)
REBIN_MAX_POINTS = 2_000_000


def _rebased(a: np.ndarray, old: GridGeometry, new: GridGeometry, fill) -> np.ndarray:
    """Per-cell values ``a`` of rectangle ``old`` laid over ``new`` (``fill`` outside ``old``)."""
    out = np.full(new.size, fill, a.dtype)
    x0, x1 = max(old.index0[0], new.index0[0]), min(old.index0[0] + old.nx, new.index0[0] + new.nx)
    y0, y1 = max(old.index0[1], new.index0[1]), min(old.index0[1] + old.ny, new.index0[1] + new.ny)
    if x1 > x0 and y1 > y0:
        src = a.reshape(old.shape)[
            y0 - old.index0[1] : y1 - old.index0[1], x0 - old.index0[0] : x1 - old.index0[0]
        ]
        out.reshape(new.shape)[
            y0 - new.index0[1] : y1 - new.index0[1], x0 - new.index0[0] : x1 - new.index0[0]
        ] = src
    return out


#: the local predictor's cloud is one dense grid while its rectangle has at most
#: ``RUN_FLOOR_CELLS`` cells, or at most ``RUN_CELLS_PER_POINT`` cells a point (and
#: ``MAX_DENSE_CELLS``); else it is a :class:`BlockedCloud` (~140 bytes a cell of the rectangle
#: over the cloud's signatures and the fit cache: 140 MB at the floor)
RUN_FLOOR_CELLS = 1_000_000
RUN_CELLS_PER_POINT = 4
#: block edge [cells] of a :class:`BlockedCloud` (a multiple of every coarse factor up to 64)
BLOCK_CELLS = 64


def run_dense_fits(geometry: GridGeometry, n_points: int) -> bool:
    """Whether a run's cloud over ``geometry`` stays one dense grid (see :data:`RUN_FLOOR_CELLS`)."""
    cells = geometry.size
    return cells <= RUN_FLOOR_CELLS or (cells <= MAX_DENSE_CELLS and cells <= RUN_CELLS_PER_POINT * n_points)


class BlockedCloud:
    """A cloud too spread out for one dense grid (a few far points, a long drive): the points
    sorted by ``BLOCK_CELLS`` x ``BLOCK_CELLS`` block of the lattice (stable: file order within a
    block), and a dense :class:`CellCloud` of the 2 x 2 blocks around a window built when asked
    (:meth:`tile`). Memory follows the points and the occupied blocks, never the rectangle; a
    cell's points (and their order) are those of the dense binning, so are its fits."""

    def __init__(self, points: np.ndarray, resolution: float, frame: str, bounds: GridGeometry):
        from roughsense.core.blocks import pair_ids

        self.resolution = float(resolution)
        self.frame = frame
        self.geometry = bounds  #: the rectangle of every point (nothing is allocated for it)
        pts = np.ascontiguousarray(points, dtype=np.float64)
        B = BLOCK_CELLS
        bx = np.floor_divide(np.floor(pts[:, 0] / self.resolution).astype(np.int64), B)
        by = np.floor_divide(np.floor(pts[:, 1] / self.resolution).astype(np.int64), B)
        bid, ux, uy = pair_ids(bx, by)
        del bx, by
        order = np.argsort(bid, kind="stable")
        self.points = pts[order]
        self.block_starts = np.searchsorted(bid[order], np.arange(ux.size + 1))
        self._index = {(int(x), int(y)): i for i, (x, y) in enumerate(zip(ux.tolist(), uy.tolist()))}
        self._tile: CellCloud | None = None

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_blocks(self) -> int:
        return len(self._index)

    def tile_geometry(self, window: GridGeometry, factor: int) -> GridGeometry:
        """The blocks holding ``window`` and the coarse cells (``factor``) of its cells."""
        B = BLOCK_CELLS
        kx0 = (window.index0[0] // factor) * factor
        ky0 = (window.index0[1] // factor) * factor
        kx1 = ((window.index0[0] + window.nx - 1) // factor + 1) * factor - 1
        ky1 = ((window.index0[1] + window.ny - 1) // factor + 1) * factor - 1
        bx0, by0, bx1, by1 = kx0 // B, ky0 // B, kx1 // B, ky1 // B
        return GridGeometry.from_keys(
            bx0 * B, by0 * B, (bx1 + 1) * B - 1, (by1 + 1) * B - 1, self.resolution, self.frame
        )

    def tile(self, geometry: GridGeometry) -> CellCloud:
        """The dense :class:`CellCloud` of the blocks of ``geometry`` (block-aligned), kept
        until another tile is asked for."""
        if self._tile is not None and self._tile.geometry == geometry:
            return self._tile
        B = BLOCK_CELLS
        parts = []
        for by in range(geometry.index0[1] // B, (geometry.index0[1] + geometry.ny) // B):
            for bx in range(geometry.index0[0] // B, (geometry.index0[0] + geometry.nx) // B):
                i = self._index.get((bx, by))
                if i is not None:
                    parts.append((i, self.points[self.block_starts[i] : self.block_starts[i + 1]]))
        # in block order: a cell lies in one block, so each cell keeps its points' file order
        pts = np.concatenate([p for _, p in sorted(parts, key=lambda t: t[0])]) if parts else np.empty((0, 3))
        self._tile = None
        self._tile = CellCloud(pts, self.resolution, self.frame, geometry=geometry)
        return self._tile


def run_cloud(
    points: np.ndarray, resolution: float, frame: str = "map", keep_src: bool = False
) -> CellCloud | BlockedCloud:
    """A run's cloud: a dense :class:`CellCloud` within the budget of :func:`run_dense_fits`,
    else a :class:`BlockedCloud` (bad coordinates raise as :class:`CellCloud` does)."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
        return CellCloud(pts, resolution, frame)
    b = key_bounds(pts, float(resolution))
    if not b[4]:
        return CellCloud(pts, resolution, frame, bounds=b)
    geo = GridGeometry.from_keys(int(b[0]), int(b[1]), int(b[2]), int(b[3]), float(resolution), frame)
    if run_dense_fits(geo, int(pts.shape[0])):
        return CellCloud(pts, resolution, frame, bounds=b, keep_src=keep_src)
    return BlockedCloud(pts, resolution, frame, geo)
