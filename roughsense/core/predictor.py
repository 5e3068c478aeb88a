"""Local V_pc prediction around the rover, reusing per-cell results whose points did not change.

The accumulated map is held as a :class:`~roughsense.core.cells.CellCloud` (points sorted by cell), so
an update touches only the cells of its window, never the whole cloud.

Batched engine (the default): the cache is a set of arrays with one row per cell of the cloud's
bounding rectangle (and one per coarse fill cell). At ingest (:meth:`LocalPredictor.set_map`) each
cell gets a 64-bit signature of its points and its z range; the cache rows are carried over to the
new rectangle by a slice copy. A cached fit stays valid while the cell's signature and the number
of its points under the height cut are unchanged — the points under a height threshold form a
nested family, so that count identifies the selection exactly. One compiled call per update
checks the window's 441 cells (most by their z range alone), fits only the cells that changed or
entered the window, and fills sparse cells from the (cached) coarse cells: no Python loop over
cells, no hashing of the window's points.

Other engines (``"open3d"``) use :class:`FitCache`: a dict keyed by cell and a hash of the
cell's selected points, recomputed every update.

Because every cell's RANSAC draws from a generator seeded by ``(seed, kx, ky)``, a cached fit is
bit-identical to a fresh one: the map does not depend on the order in which cells were computed
or cached (``tests/test_determinism.py``, ``tests/test_predictor.py``).
"""

from __future__ import annotations

import math

import numpy as np

from roughsense.config import Config
from roughsense.core.cells import REBIN_MAX_POINTS, BlockedCloud, CellCloud, run_cloud
from roughsense.core.grid import GridGeometry
from roughsense.core.kernels.cache import window_fits
from roughsense.core.kernels.hashing import cell_hashes
from roughsense.core.kernels.planefit import empty_fits
from roughsense.core.roughness import (
    CellFits,
    RoughnessResult,
    assemble_result,
    fill_from_coarse,
    fit_batched,
    get_engine,
)
from roughsense.errors import ConfigError


class FitCache:
    """Per-cell fit results keyed by (tag, kx, ky), valid while the cell's point hash matches."""

    def __init__(self):
        self._d: dict[tuple[int, int, int], tuple[int, tuple]] = {}
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._d)

    def clear(self) -> None:
        self._d.clear()

    def fits(
        self,
        fit,
        cloud: CellCloud,
        ranges,
        zref: float,
        cell_min_mode: bool,
        cfg: Config,
        tag: int = 0,
        resolution: float | None = None,
    ) -> CellFits:
        rstart, rbeg, rend, kx, ky = ranges
        C = rstart.shape[0] - 1
        zr = np.full(C, zref)
        hashes = cell_hashes(
            cloud.points.view(np.uint64),
            rstart,
            rbeg,
            rend,
            cloud.points[:, 2],
            zr,
            cell_min_mode,
            cfg.grid.height_cut,
        )
        out = CellFits(
            np.empty(C),
            np.empty(C, np.int64),
            np.empty(C),
            np.empty((C, 3)),
            np.empty(C),
            np.empty(C, np.int8),
        )
        miss = []
        d = self._d
        hl = hashes.tolist()
        kxl = kx.tolist()
        kyl = ky.tolist()
        for c in range(C):
            key = (tag, kxl[c], kyl[c])
            hit = d.get(key)
            if hit is not None and hit[0] == hl[c]:
                v = hit[1]
                out.rmse[c], out.n_points[c], out.inlier_ratio[c] = v[0], v[1], v[2]
                out.normal[c] = v[3]
                out.z[c], out.status[c] = v[4], v[5]
            else:
                miss.append(c)
        self.hits += C - len(miss)
        self.misses += len(miss)
        if miss:
            m = np.asarray(miss, np.int64)
            p = int(rstart[1] - rstart[0])  # CellCloud.ranges() gives every cell the same count of ranges
            sel = (m[:, None] * p + np.arange(p)[None, :]).ravel()
            sub = (np.arange(0, m.size * p + 1, p, dtype=np.int64), rbeg[sel], rend[sel], kx[m], ky[m])
            f = fit(cloud, sub, zr[m], cell_min_mode, cfg, resolution=resolution)
            for j, c in enumerate(miss):
                out.rmse[c], out.n_points[c], out.inlier_ratio[c] = (
                    f.rmse[j],
                    f.n_points[j],
                    f.inlier_ratio[j],
                )
                out.normal[c] = f.normal[j]
                out.z[c], out.status[c] = f.z[j], f.status[j]
                d[(tag, kxl[c], kyl[c])] = (
                    hl[c],
                    (
                        float(f.rmse[j]),
                        int(f.n_points[j]),
                        float(f.inlier_ratio[j]),
                        f.normal[j].copy(),
                        float(f.z[j]),
                        int(f.status[j]),
                    ),
                )
        return out


class ArrayFitCache:
    """The batched engine's cache: fit results in arrays indexed by cell of the cloud's rectangle
    (fine) and of the coarse rectangle covering it (fill cells), each row with the signature and
    selected-point count it was computed from (count -1 = empty row)."""

    def __init__(self, factor: int):
        self.factor = factor
        self.g0 = (0, 0, 0, 0)
        self.fine = self._rows(0)
        self.coarse = self._rows(0)
        self.hits = 0
        self.misses = 0

    @staticmethod
    def _rows(C: int):
        return (np.zeros(C, np.uint64), np.full(C, -1, np.int64), empty_fits(C))

    def __len__(self) -> int:
        return int((self.fine[1] >= 0).sum() + (self.coarse[1] >= 0).sum())

    def clear(self) -> None:
        self.fine[1][:] = -1
        self.coarse[1][:] = -1

    def coarse_rect(self, g0):
        kx0, ky0, nx, ny = g0
        f = self.factor
        if nx == 0 or ny == 0:
            return (0, 0, 0, 0)
        return (kx0 // f, ky0 // f, (kx0 + nx - 1) // f - kx0 // f + 1, (ky0 + ny - 1) // f - ky0 // f + 1)

    def rebase(self, g0) -> None:
        """Carry the rows over to the rectangle g0 = (kx0, ky0, nx, ny) (cells outside are dropped)."""
        g0 = tuple(int(v) for v in g0)
        if g0 == self.g0:
            return
        self.fine = _rebase(self.fine, self.g0, g0)
        self.coarse = _rebase(self.coarse, self.coarse_rect(self.g0), self.coarse_rect(g0))
        self.g0 = g0


def _rebase(rows, old, new):
    """The cache rows of rectangle ``old`` re-laid over rectangle ``new`` (overlap copied)."""
    out = ArrayFitCache._rows(new[2] * new[3])
    ox0, oy0, onx, ony = old
    nx0, ny0, nnx, nny = new
    x0, x1 = max(ox0, nx0), min(ox0 + onx, nx0 + nnx)
    y0, y1 = max(oy0, ny0), min(oy0 + ony, ny0 + nny)
    if x1 <= x0 or y1 <= y0:
        return out
    src = (slice(y0 - oy0, y1 - oy0), slice(x0 - ox0, x1 - ox0))
    dst = (slice(y0 - ny0, y1 - ny0), slice(x0 - nx0, x1 - nx0))
    flat_old = (rows[0], rows[1], *rows[2])
    flat_new = (out[0], out[1], *out[2])
    for a, b in zip(flat_old, flat_new):
        tail = a.shape[1:]
        b.reshape((nny, nnx) + tail)[dst] = a.reshape((ony, onx) + tail)[src]
    return out


class LocalPredictor:
    """V_pc of the window around the rover from the latest accumulated map, with a fit cache."""

    def __init__(self, cfg: Config | None = None, engine: str | None = None):
        self.cfg = cfg or Config()
        self.engine = engine or self.cfg.roughness.engine
        self._fit = get_engine(self.engine)
        self.cloud: CellCloud | BlockedCloud | None = None
        self.cache: ArrayFitCache | FitCache = (
            ArrayFitCache(self.cfg.grid.coarse_factor) if self._fit is fit_batched else FitCache()
        )
        self._buf = np.empty((256, 3))
        self._input: np.ndarray | None = None  #: the last map ingested, in its own order
        self.rebinned = 0  #: maps binned from the previous one (CellCloud.rebinned)
        self._sub = np.empty((3, max(self.cfg.roughness.score_points, 3)))

    def set_map(self, points: np.ndarray | CellCloud) -> CellCloud | BlockedCloud:
        """Ingest a new accumulated cloud (the whole map so far, as SLAM publishes it): bin it by
        cell and, for the batched engine, sign each cell and carry the cache over. Cached fits of
        cells whose points did not change stay valid."""
        g = self.cfg.grid
        if isinstance(points, CellCloud):
            if not math.isclose(points.resolution, g.resolution, rel_tol=1e-12):
                raise ConfigError(
                    f"CellCloud resolution {points.resolution} m != grid.resolution {g.resolution} m"
                )
            self.cloud, self._input = points, None
        else:
            prev, prev_in = self.cloud, self._input
            self.cloud, self._input = None, None
            pts = np.ascontiguousarray(points, dtype=np.float64)
            cloud: CellCloud | BlockedCloud | None = None
            small = pts.ndim == 2 and pts.shape[0] <= REBIN_MAX_POINTS
            if small and isinstance(prev, CellCloud) and prev_in is not None:
                cloud = CellCloud.rebinned(prev, prev_in, pts)  # only what changed since the last map
                self.rebinned += cloud is not None
            del prev, prev_in  # else freed before binning the new one (peak: one map)
            if cloud is None:
                cloud = run_cloud(pts, g.resolution, g.frame, keep_src=small)
            self.cloud = cloud
            if small and isinstance(cloud, CellCloud):
                self._input = pts  # compared with the next map
        if isinstance(self.cache, ArrayFitCache) and isinstance(self.cloud, CellCloud):
            geo = self.cloud.geometry
            self.cloud.signatures()  # computed once per cloud, at ingest
            self.cache.rebase((geo.index0[0], geo.index0[1], geo.nx, geo.ny))
        assert self.cloud is not None
        return self.cloud

    def predict(
        self, x: float, y: float, z: float, geometry: GridGeometry | None = None
    ) -> RoughnessResult | None:
        """The window around (x, y) with the height cut above z; None before any map arrived."""
        if self.cloud is None or len(self.cloud) == 0:
            return None
        g = self.cfg.grid
        geom = (
            geometry
            if geometry is not None
            else GridGeometry.window_around(x, y, g.resolution, g.window, g.frame)
        )
        c = self.cache
        cloud = self.cloud
        if isinstance(cloud, BlockedCloud):  # the dense tile of the blocks around the window
            cloud = cloud.tile(cloud.tile_geometry(geom, g.coarse_factor if g.fill_from_coarse else 1))
            if isinstance(c, ArrayFitCache):
                t = cloud.geometry
                c.rebase((t.index0[0], t.index0[1], t.nx, t.ny))
        if isinstance(c, FitCache):
            fits = c.fits(self._fit, cloud, cloud.ranges(geom), z, False, self.cfg)
            filled = np.zeros(geom.size, bool)
            if g.fill_from_coarse:
                filled = self._fill(cloud, c, geom, fits, z)
            return assemble_result(geom, fits, filled, self.cfg)
        rc = self.cfg.roughness
        sig, zlo, zhi = cloud.signatures()
        out, filled, hits, misses, self._buf = window_fits(
            cloud.points,
            cloud.starts,
            c.g0,
            sig,
            zlo,
            zhi,
            (geom.index0[0], geom.index0[1], geom.nx, geom.ny),
            float(z),
            g.height_cut,
            rc.seed,
            rc.iterations,
            rc.inlier_threshold,
            rc.score_points,
            g.min_points,
            rc.refine,
            cloud.resolution,
            g.coarse_factor,
            g.fill_from_coarse,
            c.fine[0],
            c.fine[1],
            c.fine[2],
            c.coarse[0],
            c.coarse[1],
            c.coarse[2],
            self._buf,
            self._sub,
        )
        c.hits += hits
        c.misses += misses
        return assemble_result(geom, CellFits(*out), filled, self.cfg)

    def _fill(
        self, cloud: CellCloud, cache: FitCache, geom: GridGeometry, fits: CellFits, z: float
    ) -> np.ndarray:
        """Coarse fill of the plain (non-compiled) path, with the coarse fits cached too."""
        tag = self.cfg.grid.coarse_factor

        def cached(cloud, ranges, zref, cell_min_mode, cfg, resolution=None):
            return cache.fits(self._fit, cloud, ranges, z, cell_min_mode, cfg, tag=tag, resolution=resolution)

        return fill_from_coarse(cloud, geom, fits, cached, z, False, self.cfg)
