"""The plain per-cell Open3D loop the benchmarks compare against (what one writes without our core).

- binning: numpy ``floor`` keys, a stable ``argsort`` by cell and ``np.unique`` for the cell starts;
- per cell: the height cut, ``PointCloud.segment_plane(threshold, 3, iterations, probability)``,
  then the RMSE of all the cell's point-to-plane residuals in numpy (no refit, no coarse fill);
- per update: a numpy mask over the *whole* cloud selects the window's points (5 m square, at
  most ``height_cut`` above the rover), which are binned and fitted cell by cell — no cache.

``probability`` is Open3D's: the default (0.99999999) lets it stop adaptively after a few
hypotheses on rover maps; ``1.0`` forces all ``iterations`` hypotheses, the same number as our
batched engine.
"""

from __future__ import annotations

import math

import numpy as np

O3D_DEFAULT_PROBABILITY = 0.99999999


def bin_cells(points: np.ndarray, res: float):
    """(sorted points, cell keys (kx, ky) of each non-empty cell, starts[ncells + 1])."""
    kx = np.floor(points[:, 0] / res).astype(np.int64)
    ky = np.floor(points[:, 1] / res).astype(np.int64)
    kx0, ky0 = kx.min(), ky.min()
    nx = int(kx.max() - kx0) + 1
    key = (ky - ky0) * nx + (kx - kx0)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    uniq, first = np.unique(sk, return_index=True)
    starts = np.r_[first, sk.size]
    return points[order], np.c_[uniq % nx + kx0, uniq // nx + ky0], starts


def fit_cell(o3d, pts: np.ndarray, thr: float, iterations: int, probability: float) -> float:
    """RMSE [m] of the cell's point-to-plane residuals to Open3D's RANSAC plane."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    model, _ = pcd.segment_plane(thr, 3, iterations, probability)
    a, b, c, d = model
    nn = math.sqrt(a * a + b * b + c * c)
    r = (pts @ np.array([a, b, c]) + d) / nn
    return math.sqrt(float(r @ r) / r.size)


def fit_binned(o3d, spts, keys, starts, cfg, probability, zref=None, max_cells=None):
    """Fit every binned cell (or the first ``max_cells`` non-sparse ones, spread over the map).
    Returns (rmse per fitted cell, keys, points in the fitted cells' ranges)."""
    g, rc = cfg.grid, cfg.roughness
    out, ks, used = [], [], 0
    ncell = starts.size - 1
    idx = range(ncell)
    if max_cells is not None and ncell > max_cells:
        idx = np.unique(np.linspace(0, ncell - 1, max_cells).astype(np.int64))
    for c in idx:
        p = spts[starts[c] : starts[c + 1]]
        used += p.shape[0]
        z = p[:, 2]
        p = p[z <= (z.min() if zref is None else zref) + g.height_cut]
        if p.shape[0] < g.min_points:
            continue
        out.append(fit_cell(o3d, p, rc.inlier_threshold, rc.iterations, probability))
        ks.append(keys[c])
    return np.array(out), np.array(ks).reshape(-1, 2), used


def whole_map(points, cfg, probability=O3D_DEFAULT_PROBABILITY, max_cells=None):
    """Whole-map pass from raw points: (rmse, keys, points covered by the fitted range)."""
    import open3d as o3d

    spts, keys, starts = bin_cells(points, cfg.grid.resolution)
    return fit_binned(o3d, spts, keys, starts, cfg, probability, max_cells=max_cells)


def window_update(points, x, y, z, cfg, probability=O3D_DEFAULT_PROBABILITY):
    """One local prediction: mask the whole cloud, bin the window, fit each cell."""
    import open3d as o3d

    g = cfg.grid
    res = g.resolution
    h = int(math.floor(g.window / (2.0 * res) + 1e-9))
    kx, ky = math.floor(x / res), math.floor(y / res)
    x0, x1 = (kx - h) * res, (kx + h + 1) * res
    y0, y1 = (ky - h) * res, (ky + h + 1) * res
    px, py, pz = points[:, 0], points[:, 1], points[:, 2]
    m = (px >= x0) & (px < x1) & (py >= y0) & (py < y1) & (pz <= z + g.height_cut)
    sub = points[m]
    if sub.shape[0] == 0:
        return np.zeros(0)
    spts, keys, starts = bin_cells(sub, res)
    rm, _, _ = fit_binned(o3d, spts, keys, starts, cfg, probability, zref=np.inf)
    return rm
