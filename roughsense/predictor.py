"""Local V_pc prediction around the rover, reusing per-cell results whose points did not change.

The accumulated map is held as a :class:`~roughsense.cells.CellCloud` (points sorted by cell), so
an update touches only the cells of its window, never the whole cloud. Each cell's fit is cached
under its lattice key together with a 64-bit hash of the points it was computed from (after the
height cut); when the window moves by one cell, or a new map message leaves a cell's points
unchanged, the cached fit is reused. Because every cell's RANSAC draws from a generator seeded by
``(seed, kx, ky)``, a cached fit is bit-identical to a fresh one: the map does not depend on the
order in which cells were computed or cached.
"""

from __future__ import annotations

import numpy as np

from . import _kernels as K
from .cells import CellCloud
from .config import Config
from .grid import GridGeometry
from .roughness import ENGINES, CellFits, RoughnessResult, _result

_FIELDS = ("rmse", "n_points", "inlier_ratio", "normal", "z", "status")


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

    def fits(self, fit, cloud: CellCloud, ranges, zref: float, cell_min_mode: bool, cfg: Config,
             tag: int = 0) -> CellFits:
        rstart, rbeg, rend, kx, ky = ranges
        C = rstart.shape[0] - 1
        zr = np.full(C, zref)
        hashes = K.cell_hashes(cloud.points.view(np.uint64), rstart, rbeg, rend, cloud.points[:, 2], zr,
                               cell_min_mode, cfg.grid.height_cut)
        out = CellFits(np.empty(C), np.empty(C, np.int64), np.empty(C), np.empty((C, 3)), np.empty(C),
                       np.empty(C, np.int8))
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
            per = np.diff(rstart)
            if np.all(per == per[0]):
                p = int(per[0])
                sel = (m[:, None] * p + np.arange(p)[None, :]).ravel()
                sub = (np.arange(0, m.size * p + 1, p, dtype=np.int64), rbeg[sel], rend[sel], kx[m], ky[m])
            else:  # pragma: no cover - ranges() always gives equal counts per cell
                raise ValueError("ranges with unequal counts per cell")
            f = fit(cloud, sub, zr[m], cell_min_mode, cfg)
            for j, c in enumerate(miss):
                out.rmse[c], out.n_points[c], out.inlier_ratio[c] = f.rmse[j], f.n_points[j], f.inlier_ratio[j]
                out.normal[c] = f.normal[j]
                out.z[c], out.status[c] = f.z[j], f.status[j]
                d[(tag, kxl[c], kyl[c])] = (hl[c], (float(f.rmse[j]), int(f.n_points[j]), float(f.inlier_ratio[j]),
                                                    f.normal[j].copy(), float(f.z[j]), int(f.status[j])))
        return out


class LocalPredictor:
    """V_pc of the window around the rover from the latest accumulated map, with a fit cache."""

    def __init__(self, cfg: Config | None = None, engine: str | None = None):
        self.cfg = cfg or Config()
        self.engine = engine or self.cfg.roughness.engine
        self._fit = ENGINES[self.engine]
        self.cloud: CellCloud | None = None
        self.cache = FitCache()
        self.map_version = 0

    def set_map(self, points: np.ndarray) -> CellCloud:
        """Ingest a new accumulated cloud (the whole map so far, as SLAM publishes it)."""
        g = self.cfg.grid
        self.cloud = CellCloud(points, g.resolution, g.frame)
        self.map_version += 1
        return self.cloud

    def predict(self, x: float, y: float, z: float, geometry: GridGeometry | None = None) -> RoughnessResult | None:
        """The window around (x, y) with the height cut above z; None before any map arrived."""
        if self.cloud is None or len(self.cloud) == 0:
            return None
        g = self.cfg.grid
        geom = geometry or GridGeometry.window_around(x, y, g.resolution, g.window, g.frame)
        fits = self.cache.fits(self._fit, self.cloud, self.cloud.ranges(geom), z, False, self.cfg)
        filled = np.zeros(geom.size, bool)
        if g.fill_from_coarse:
            filled = self._fill(geom, fits, z)
        return _result(geom, fits, filled, self.cfg)

    def _fill(self, geom: GridGeometry, fits: CellFits, z: float) -> np.ndarray:
        g = self.cfg.grid
        f = g.coarse_factor
        need = (fits.status == K.EMPTY) | (fits.status == K.SPARSE)
        filled = np.zeros(geom.size, bool)
        if not need.any():
            return filled
        kx, ky = (a.ravel() for a in geom.keys())
        ck = np.unique(np.c_[np.floor_divide(kx[need], f), np.floor_divide(ky[need], f)], axis=0)
        coarse = GridGeometry.from_keys(int(ck[:, 0].min()), int(ck[:, 1].min()), int(ck[:, 0].max()),
                                        int(ck[:, 1].max()), g.resolution * f, g.frame)
        cf = self.cache.fits(self._fit, self.cloud, self.cloud.ranges(coarse, factor=f), z, False, self.cfg, tag=f)
        ckx, cky = (a.ravel() for a in coarse.keys())
        idx = np.flatnonzero(need)
        lin = (np.floor_divide(ky[idx], f) - coarse.index0[1]) * coarse.nx + (np.floor_divide(kx[idx], f) - coarse.index0[0])
        ok = cf.status[lin] == K.OK
        idx, lin = idx[ok], lin[ok]
        fits.rmse[idx] = cf.rmse[lin]
        fits.inlier_ratio[idx] = cf.inlier_ratio[lin]
        fits.normal[idx] = cf.normal[lin]
        fits.z[idx] = cf.z[lin]
        filled[idx] = True
        return filled
