"""Per-cell plane fit and the point-cloud vibration proxy (paper Eq. 1).

For each cell: keep the points at most ``height_cut`` above the rover (whole-map mode: above the
cell's lowest point), fit a plane by RANSAC (``iterations`` 3-point hypotheses, inliers within
``inlier_threshold``), refit it by least squares on its inliers, and take the RMSE of the
point-to-plane residuals of *all* the cell's points: ``V_pc_hat = sqrt(sum r_i^2 / N)``. The RMSE is
slope-independent (residuals are orthogonal to the fitted plane). ``V_pc = clip(V_pc_hat / pc_max,
0, 1)``. Cells with fewer than ``min_points`` are unknown (NaN) or, if ``fill_from_coarse``, take
the value of the ``coarse_factor``-times coarser cell they lie in and are flagged ``filled``.

Two engines behind one function (``ENGINES``):

- ``"open3d"`` — the reference: Open3D ``PointCloud.segment_plane`` per cell, then the same refit
  and RMSE. Open3D stops adaptively (its ``probability``) and is seeded through
  ``open3d.utility.random.seed``; with several OpenMP threads its hypotheses may differ between
  runs (set ``OMP_NUM_THREADS=1`` for repeatable reference numbers).
- ``"batched"`` — ours: one compiled pass over all cells, all ``iterations`` hypotheses, each
  scored on a fixed subset of at most ``score_points`` points, with a random generator seeded per
  cell from ``(seed, kx, ky)``: bit-identical whatever the order or grouping of the cells.

Where we differ from the original C++ node on purpose: residuals are ``n.p - d`` for the plane
``n.p = d`` (the node added D), the inlier threshold is a real distance in metres (the node's was
an integer 1 m), and the proxy is the RMSE of the residuals (the node used the std of absolute
distances).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from roughsense.config import Config
from roughsense.core.cells import CellCloud
from roughsense.core.grid import GridGeometry
from roughsense.core.kernels.planefit import (
    center_and_check,
    empty_fits,
    finish_plane,
    fit_cells,
    fit_cells_parallel,
    gather_select,
)
from roughsense.core.layers import NO_POINTS, Status
from roughsense.errors import ArgumentError, PointCloudError

#: fields of :class:`CellFits`, in the order the kernels return them
FIT_FIELDS = ("rmse", "n_points", "inlier_ratio", "normal", "z", "status")


@dataclass
class CellFits:
    """Raw per-cell fit results (flat arrays, one entry per cell)."""

    rmse: np.ndarray
    n_points: np.ndarray
    inlier_ratio: np.ndarray
    normal: np.ndarray
    z: np.ndarray
    status: np.ndarray


@dataclass
class RoughnessResult:
    """Per-cell roughness over a grid; every array is shaped ``geometry.shape`` (normal: (..., 3))."""

    geometry: GridGeometry
    rmse: np.ndarray  # V_pc_hat [m]
    v_pc: np.ndarray  # normalised [0, 1]
    n_points: np.ndarray  # points used (after the height cut)
    inlier_ratio: np.ndarray  # fraction of the cell's points within the inlier threshold
    normal: np.ndarray  # unit plane normal, nz >= 0
    slope_deg: np.ndarray  # angle of the plane to the horizontal [deg]
    z: np.ndarray  # plane height at the cell centre [m]
    status: np.ndarray  # a roughsense.core.layers.Status code per cell
    filled: np.ndarray  # True where the value comes from the coarser cell
    stats: dict = field(default_factory=dict)

    @property
    def known(self) -> np.ndarray:
        return np.isfinite(self.v_pc)

    def layers(self) -> dict[str, np.ndarray]:
        """The cost-map layers of this result (float32, NaN = unknown)."""
        f = np.float32
        return {
            "v_pc": self.v_pc.astype(f),
            "v_pc_raw": self.rmse.astype(f),
            "n_points": self.n_points.astype(f),
            "inlier_ratio": self.inlier_ratio.astype(f),
            "slope_deg": self.slope_deg.astype(f),
            "normal_x": self.normal[..., 0].astype(f),
            "normal_y": self.normal[..., 1].astype(f),
            "normal_z": self.normal[..., 2].astype(f),
            "z": self.z.astype(f),
            "status": self.status.astype(f),
            "filled": self.filled.astype(f),
        }

    def to_costmap(self, meta: dict | None = None):
        from roughsense.core.costmap import CostMap

        return CostMap(self.geometry, self.layers(), meta=dict(meta or {}, **self.stats))


# ---------------------------------------------------------------------------------------------
def fit_batched(
    cloud: CellCloud,
    ranges,
    zref: np.ndarray,
    cell_min_mode: bool,
    cfg: Config,
    resolution: float | None = None,
) -> CellFits:
    """The batched engine over the cells described by ``ranges`` (see :meth:`CellCloud.ranges`).
    ``resolution``: edge of those cells [m] (default the cloud's; coarse fill cells are larger)."""
    rstart, rbeg, rend, kx, ky = ranges
    rc, g = cfg.roughness, cfg.grid
    args = (
        cloud.points,
        rstart,
        rbeg,
        rend,
        kx,
        ky,
        zref,
        cell_min_mode,
        g.height_cut,
        rc.seed,
        rc.iterations,
        rc.inlier_threshold,
        rc.score_points,
        g.min_points,
        rc.refine,
        cloud.resolution if resolution is None else resolution,
    )
    threads = _threads(rc.threads)
    if threads > 1 and rstart.shape[0] > 4000:
        import numba

        prev = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            out = fit_cells_parallel(*args, 8 * threads)
        finally:
            numba.set_num_threads(prev)
    else:
        out = fit_cells(*args)
    return CellFits(*out)


def _threads(n: int) -> int:
    """Threads for whole-map passes: ``n``, or every core numba may use when ``n == 0``."""
    import numba

    return max(1, min(numba.config.NUMBA_NUM_THREADS, n if n > 0 else numba.config.NUMBA_NUM_THREADS))


def fit_open3d(
    cloud: CellCloud,
    ranges,
    zref: np.ndarray,
    cell_min_mode: bool,
    cfg: Config,
    resolution: float | None = None,
) -> CellFits:
    """The reference engine: Open3D ``segment_plane`` cell by cell (same selection, refit, RMSE)."""
    import open3d as o3d

    rstart, rbeg, rend, kx, ky = ranges
    rc, g = cfg.roughness, cfg.grid
    C = rstart.shape[0] - 1
    fits = CellFits(*empty_fits(C))
    sizes = np.add.reduceat(rend - rbeg, rstart[:-1]) if C else np.zeros(0, np.int64)
    buf = np.empty((max(int(sizes.max()) if C else 1, 1), 3))
    o3d.utility.random.seed(rc.seed)
    res = cloud.resolution if resolution is None else resolution
    for c in range(C):
        n = gather_select(cloud.points, rstart, rbeg, rend, c, zref[c], cell_min_mode, g.height_cut, buf)
        fits.n_points[c] = n
        if n == 0:
            fits.status[c] = Status.EMPTY
            continue
        if n < g.min_points:
            fits.status[c] = Status.SPARSE
            continue
        mx, my, mz, collinear = center_and_check(buf, n)
        if collinear:
            fits.status[c] = Status.DEGENERATE
            continue
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(buf[:n]))
        try:
            model, _ = pcd.segment_plane(rc.inlier_threshold, 3, rc.iterations)
        except RuntimeError:
            fits.status[c] = Status.DEGENERATE
            continue
        a, b, cc, d = (float(v) for v in model)
        nn = np.sqrt(a * a + b * b + cc * cc)
        if not nn > 0:
            fits.status[c] = Status.DEGENERATE
            continue
        e, ir, nx, ny, nz, px, py, pz = finish_plane(
            buf, n, a / nn, b / nn, cc / nn, -d / nn, rc.inlier_threshold, rc.refine
        )
        fits.rmse[c], fits.inlier_ratio[c] = e, ir
        fits.normal[c] = (nx, ny, nz)
        qx, qy = (kx[c] + 0.5) * res - mx, (ky[c] + 0.5) * res - my
        fits.z[c] = mz + pz - ((nx * (qx - px) + ny * (qy - py)) / nz if nz > 0.05 else 0.0)
    return fits


Engine = Callable[..., CellFits]  # (cloud, ranges, zref, cell_min_mode, cfg, resolution=None)
ENGINES: dict[str, Engine] = {"batched": fit_batched, "open3d": fit_open3d}


def get_engine(name: str) -> Engine:
    """The roughness engine registered as ``name`` (:data:`ENGINES`)."""
    try:
        return ENGINES[name]
    except KeyError:
        raise ArgumentError(
            f"unknown roughness engine {name!r}: expected one of {', '.join(ENGINES)}"
        ) from None


# ---------------------------------------------------------------------------------------------
def compute_roughness(
    cloud: CellCloud | np.ndarray,
    cfg: Config | None = None,
    pose: tuple | None = None,
    geometry: GridGeometry | None = None,
    engine: str | None = None,
    progress: Callable[[int], object] | None = None,
) -> RoughnessResult:
    """V_pc per cell of the whole map (default), of the window around ``pose = (x, y, z)``, or of
    an explicit ``geometry``. ``cloud`` is a :class:`CellCloud` or an (n, 3) array [m].
    ``progress``: called with the number of points fitted after each chunk of cells (e.g. a
    progress bar's ``update``); they add up to the points of the grid's cells."""
    cfg = cfg or Config()
    g = cfg.grid
    if not isinstance(cloud, CellCloud):
        cloud = CellCloud(np.asarray(cloud, dtype=np.float64), g.resolution, g.frame)
    if len(cloud) == 0:
        raise PointCloudError("the point cloud is empty: no cell can be computed")
    cell_min_mode = pose is None
    if geometry is None:
        geometry = (
            GridGeometry.window_around(pose[0], pose[1], g.resolution, g.window, g.frame)
            if pose is not None
            else cloud.geometry
        )
    fit = get_engine(engine or cfg.roughness.engine)
    zr = float(pose[2]) if pose is not None else 0.0
    fits = fit_chunked(fit, cloud, cloud.ranges(geometry), zr, cell_min_mode, cfg, progress)
    if not np.any(fits.n_points):
        where = (
            f"the {g.window} m window around ({pose[0]:.2f}, {pose[1]:.2f})"
            if pose is not None
            else "the grid"
        )
        raise PointCloudError(
            f"no point of the cloud ({len(cloud)} points) falls in {where}"
            + (f" at most {g.height_cut} m above z = {zr:.2f}" if pose is not None else "")
        )
    filled = np.zeros(geometry.size, bool)
    if g.fill_from_coarse:
        filled = fill_from_coarse(cloud, geometry, fits, fit, zr, cell_min_mode, cfg)
    return assemble_result(geometry, fits, filled, cfg)


def fit_chunked(
    fit: Engine,
    cloud: CellCloud,
    ranges,
    zr: float,
    cell_min_mode: bool,
    cfg: Config,
    progress: Callable[[int], object] | None = None,
    chunk_cells: int = 20000,
) -> CellFits:
    """Fit the cells of ``ranges`` in chunks of ``chunk_cells``, reporting the points of each
    chunk to ``progress`` (the results do not depend on the chunking). Without ``progress`` the
    batched engine fits every cell in one call."""
    rstart, rbeg, rend, kx, ky = ranges
    n_cells = rstart.shape[0] - 1
    if n_cells <= chunk_cells or (progress is None and fit is fit_batched):
        out = fit(cloud, ranges, np.full(n_cells, zr), cell_min_mode, cfg)
        if progress is not None:
            progress(int((rend - rbeg).sum()))
        return out
    parts = []
    for a in range(0, n_cells, chunk_cells):
        b = min(n_cells, a + chunk_cells)
        r0, r1 = rstart[a], rstart[b]
        sub = (rstart[a : b + 1] - r0, rbeg[r0:r1], rend[r0:r1], kx[a:b], ky[a:b])
        parts.append(fit(cloud, sub, np.full(b - a, zr), cell_min_mode, cfg))
        if progress is not None:
            progress(int((rend[r0:r1] - rbeg[r0:r1]).sum()))
    return CellFits(*(np.concatenate([getattr(p, f) for p in parts]) for f in FIT_FIELDS))


def fill_from_coarse(
    cloud: CellCloud,
    geometry: GridGeometry,
    fits: CellFits,
    fit: Engine,
    zr: float,
    cell_min_mode: bool,
    cfg: Config,
) -> np.ndarray:
    """Give the empty and sparse cells of ``fits`` (over ``geometry``) the fit of the
    ``coarse_factor``-times coarser cell they lie in, where that one has a plane; ``fits`` is
    updated in place. Returns the flat mask of the filled cells."""
    g = cfg.grid
    f = g.coarse_factor
    need = np.isin(fits.status, NO_POINTS)
    filled = np.zeros(geometry.size, bool)
    if not need.any():
        return filled
    kx, ky = (a.ravel() for a in geometry.keys())  # noqa: SIM118 - GridGeometry.keys(), not a dict
    ckx, cky = np.floor_divide(kx[need], f), np.floor_divide(ky[need], f)
    # only the coarse cells that some sparse fine cell needs (row-major, as over their rectangle)
    x0, y0 = int(ckx.min()), int(cky.min())
    w = int(ckx.max()) - x0 + 1
    uniq, inv = np.unique((cky - y0) * w + (ckx - x0), return_inverse=True)
    inv = inv.ravel()
    ranges = cloud.ranges_of(uniq % w + x0, uniq // w + y0, factor=f)
    cfits = fit(cloud, ranges, np.full(uniq.size, zr), cell_min_mode, cfg, resolution=g.resolution * f)
    ok = cfits.status[inv] == Status.OK
    idx = np.flatnonzero(need)[ok]
    src = inv[ok]
    fits.rmse[idx] = cfits.rmse[src]
    fits.inlier_ratio[idx] = cfits.inlier_ratio[src]
    fits.normal[idx] = cfits.normal[src]
    fits.z[idx] = cfits.z[src]
    filled[idx] = True
    return filled


def assemble_result(
    geometry: GridGeometry, fits: CellFits, filled: np.ndarray, cfg: Config
) -> RoughnessResult:
    """The gridded :class:`RoughnessResult` of flat cell fits: V_pc, slope, status counts."""
    shp = geometry.shape
    rmse = fits.rmse.reshape(shp)
    v_pc = np.clip(rmse / cfg.roughness.pc_max, 0.0, 1.0)
    normal = fits.normal.reshape(shp + (3,))
    slope = np.degrees(np.arccos(np.clip(np.abs(normal[..., 2]), 0.0, 1.0)))
    st = fits.status
    stats = {
        "cells": int(st.size),
        "known": int(np.isfinite(fits.rmse).sum()),
        "ok": int((st == Status.OK).sum()),
        "filled": int(filled.sum()),
        "empty": int((st == Status.EMPTY).sum()),
        "sparse": int((st == Status.SPARSE).sum()),
        "degenerate": int((st == Status.DEGENERATE).sum()),
    }
    if stats["degenerate"]:
        warnings.warn(
            f"{stats['degenerate']} cell(s) are degenerate (their points do not span a plane, e.g. "
            f"collinear): left unknown",
            stacklevel=3,
        )
    return RoughnessResult(
        geometry,
        rmse,
        v_pc,
        fits.n_points.reshape(shp),
        fits.inlier_ratio.reshape(shp),
        normal,
        slope,
        fits.z.reshape(shp),
        st.reshape(shp),
        filled.reshape(shp),
        stats,
    )
