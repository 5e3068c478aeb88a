"""Binning of points by lattice cell: the bounding rectangle of the keys and a stable counting sort
of the points by cell (the CSR layout of :class:`~roughsense.core.cells.CellCloud`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def key_bounds(pts, res):
    """(kx_min, ky_min, kx_max, ky_max, all_finite) of ``floor(p / res)`` over the points."""
    kx0 = ky0 = np.iinfo(np.int64).max
    kx1 = ky1 = np.iinfo(np.int64).min
    for i in range(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(pts[i, 2])):
            return 0, 0, 0, 0, False
        kx = np.int64(math.floor(x / res))
        ky = np.int64(math.floor(y / res))
        kx0 = min(kx0, kx)
        kx1 = max(kx1, kx)
        ky0 = min(ky0, ky)
        ky1 = max(ky1, ky)
    return kx0, ky0, kx1, ky1, True


@njit(cache=True)
def bin_points(pts, res, kx0, ky0, nx, ny, lin):
    """Stable counting sort of the points by lattice cell over the rectangle (kx0, ky0, nx, ny).
    ``lin``: scratch of n integers (int32 if nx * ny fits) for the cell ids. Returns (sorted
    points, starts[nx*ny + 1])."""
    n = pts.shape[0]
    ncell = nx * ny
    starts = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        c = (np.int64(math.floor(pts[i, 1] / res)) - ky0) * nx + (np.int64(math.floor(pts[i, 0] / res)) - kx0)
        lin[i] = c
        starts[c + 1] += 1
    for c in range(ncell):
        starts[c + 1] += starts[c]
    pos = starts[:-1].copy()
    out = np.empty((n, 3))
    for i in range(n):
        c = lin[i]
        j = pos[c]
        out[j, 0] = pts[i, 0]
        out[j, 1] = pts[i, 1]
        out[j, 2] = pts[i, 2]
        pos[c] = j + 1
    return out, starts
