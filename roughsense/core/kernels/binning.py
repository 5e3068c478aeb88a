"""Binning of points by lattice cell: the bounding rectangle of the keys and a stable counting sort
of the points by cell (the CSR layout of :class:`~roughsense.core.cells.CellCloud`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_EXP = np.uint64(0x7FF0000000000000)  # exponent bits of a float64: all set for inf and NaN
#: |x|, |y| [m] beyond which key_bounds reports the cloud as unusable (roughsense.core.cells.MAX_COORD_M):
#: keys stay far inside int64 at any resolution >= 1e-9 m, so no cell id can overflow
MAX_COORD = 1e8


@njit(cache=True, fastmath={"nnan", "nsz"})
def _extent(pts, u):
    """(x_min, y_min, x_max, y_max, any non-finite coordinate) in one vectorised pass; ``u`` is
    ``pts`` viewed as uint64 (the finiteness test is on the exponent bits, which the fast-math
    flags of the min / max do not touch; the extremes are only used when every value is finite)."""
    x0 = np.inf
    y0 = np.inf
    x1 = -np.inf
    y1 = -np.inf
    bad = False
    for i in range(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        x0 = min(x0, x)
        x1 = max(x1, x)
        y0 = min(y0, y)
        y1 = max(y1, y)
        bad = bad | ((u[i, 0] & _EXP) == _EXP) | ((u[i, 1] & _EXP) == _EXP) | ((u[i, 2] & _EXP) == _EXP)
    return x0, y0, x1, y1, bad


@njit(cache=True, nogil=True)
def key_bounds(pts, res):
    """(kx_min, ky_min, kx_max, ky_max, usable) of ``floor(p / res)`` over the points
    (C-contiguous (n, 3), ``res > 0``); ``usable`` is False (and the keys 0) when a coordinate is
    not finite or an x / y lies beyond :data:`MAX_COORD`. Division by ``res > 0`` and ``floor``
    are monotone, so the extreme keys are the keys of the extreme coordinates: one pass without a
    division."""
    if pts.shape[0] == 0:
        return (
            np.iinfo(np.int64).max,
            np.iinfo(np.int64).max,
            np.iinfo(np.int64).min,
            np.iinfo(np.int64).min,
            True,
        )
    x0, y0, x1, y1, bad = _extent(pts, pts.view(np.uint64))
    if bad or not (max(abs(x0), abs(x1), abs(y0), abs(y1)) <= MAX_COORD):
        return 0, 0, 0, 0, False
    return (
        np.int64(math.floor(x0 / res)),
        np.int64(math.floor(y0 / res)),
        np.int64(math.floor(x1 / res)),
        np.int64(math.floor(y1 / res)),
        True,
    )


@njit(cache=True)
def _cell_ids(pts, res, kx0, ky0, nx, lin):
    """lin[i] = the row-major cell of point i over the rectangle at (kx0, ky0) of width nx
    (a loop without stores to shared memory: vectorised)."""
    for i in range(pts.shape[0]):
        lin[i] = (np.int64(math.floor(pts[i, 1] / res)) - ky0) * nx + (
            np.int64(math.floor(pts[i, 0] / res)) - kx0
        )


@njit(cache=True)
def _cell_ids_scaled(pts, inv, kx0, ky0, nx, lin):
    """:func:`_cell_ids` with ``p * inv`` for ``p / res`` where ``inv = 1 / res`` and ``res`` is a
    power of two: both are the correctly rounded value of the same real number, bit for bit."""
    for i in range(pts.shape[0]):
        lin[i] = (np.int64(math.floor(pts[i, 1] * inv)) - ky0) * nx + (
            np.int64(math.floor(pts[i, 0] * inv)) - kx0
        )


@njit(cache=True, nogil=True)
def _cell_starts(pts, res, kx0, ky0, nx, ny, lin):
    """The cell id of every point into ``lin`` and the start of every cell in the sorted order
    (starts[nx*ny + 1], a prefix sum of the counts)."""
    n = pts.shape[0]
    ncell = nx * ny
    if math.frexp(res)[0] == 0.5:  # res = 2^k (0.25 m, the default): a multiplication, exactly
        _cell_ids_scaled(pts, 1.0 / res, kx0, ky0, nx, lin)
    else:
        _cell_ids(pts, res, kx0, ky0, nx, lin)
    starts = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        starts[lin[i] + 1] += 1
    for c in range(ncell):
        starts[c + 1] += starts[c]
    return starts


@njit(cache=True, nogil=True)
def bin_points(pts, res, kx0, ky0, nx, ny, lin):
    """Stable counting sort of the points by lattice cell over the rectangle (kx0, ky0, nx, ny).
    ``lin``: scratch of n integers (int32 if nx * ny fits) for the cell ids. Returns (sorted
    points, starts[nx*ny + 1])."""
    n = pts.shape[0]
    starts = _cell_starts(pts, res, kx0, ky0, nx, ny, lin)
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


@njit(cache=True, nogil=True)
def common_prefix(a, b):
    """How many leading points (rows of two (n, 3) uint64 views of float64 clouds) are equal bit
    for bit."""
    n = min(a.shape[0], b.shape[0])
    for i in range(n):
        if a[i, 0] != b[i, 0] or a[i, 1] != b[i, 1] or a[i, 2] != b[i, 2]:
            return i
    return n


@njit(cache=True, nogil=True)
def bin_points_src(pts, res, kx0, ky0, nx, ny, lin):
    """:func:`bin_points`, and ``src``: the index in ``pts`` of each sorted point (int32)."""
    n = pts.shape[0]
    starts = _cell_starts(pts, res, kx0, ky0, nx, ny, lin)
    pos = starts[:-1].copy()
    out = np.empty((n, 3))
    src = np.empty(n, np.int32)
    for i in range(n):
        c = lin[i]
        j = pos[c]
        out[j, 0] = pts[i, 0]
        out[j, 1] = pts[i, 1]
        out[j, 2] = pts[i, 2]
        src[j] = i
        pos[c] = j + 1
    return out, starts, src


@njit(cache=True, nogil=True)
def _first_at_least(a, b, e, L):
    """The first index in [b, e) with ``a[k] >= L`` (``a`` increasing there), else e."""
    lo = b
    hi = e
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] < L:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True)
def rebin_prefix(opts, ostarts, osrc, og, L, sub, res, ng, lin):
    """The stable counting sort, over the rectangle ``ng = (kx0, ky0, nx, ny)``, of a cloud whose
    first ``L`` points are those of a previous cloud (sorted as ``opts``, ``ostarts``, ``osrc``
    over ``og``) and whose other points are ``sub`` (C-contiguous): a cell holds its points in
    file order, so its first points are the previous cloud's points of index < L (copied as
    runs), followed by its points of ``sub`` (binned). ``lin``: scratch of ``len(sub)`` integers.
    Returns (sorted points, starts, src, changed: the cells of ``ng`` whose points differ from
    the previous cloud's)."""
    ns = sub.shape[0]
    n = L + ns
    okx0, oky0, onx, ony = og
    nkx0, nky0, nnx, nny = ng
    ncell = nnx * nny
    if math.frexp(res)[0] == 0.5:
        _cell_ids_scaled(sub, 1.0 / res, nkx0, nky0, nnx, lin)
    else:
        _cell_ids(sub, res, nkx0, nky0, nnx, lin)
    cnt = np.zeros(ncell + 1, np.int64)
    changed = np.zeros(ncell, np.bool_)
    for i in range(ns):
        cnt[lin[i] + 1] += 1
        changed[lin[i]] = True
    pre = np.zeros(ncell, np.int64)  # prefix points of each new cell
    for r in range(ony):
        row = oky0 + r - nky0
        for q in range(onx):
            oc = r * onx + q
            b = ostarts[oc]
            e = ostarts[oc + 1]
            if e == b:
                continue
            k = _first_at_least(osrc, b, e, L)
            col = okx0 + q - nkx0
            if 0 <= col < nnx and 0 <= row < nny:
                c = row * nnx + col
                pre[c] = k - b
                cnt[c + 1] += k - b
                if k < e:
                    changed[c] = True  # points of index >= L left the cell
    for c in range(ncell):
        cnt[c + 1] += cnt[c]
    out = np.empty((n, 3))
    src = np.empty(n, np.int32)
    pos = cnt[:-1].copy()
    of = opts.reshape(-1)
    nf = out.reshape(-1)
    for r in range(ony):
        row = oky0 + r - nky0
        if not 0 <= row < nny:
            continue
        for q in range(onx):
            col = okx0 + q - nkx0
            if not 0 <= col < nnx:
                continue
            c = row * nnx + col
            m = pre[c]
            if m == 0:
                continue
            b = ostarts[r * onx + q]
            j = pos[c]
            nf[3 * j : 3 * (j + m)] = of[3 * b : 3 * (b + m)]
            src[j : j + m] = osrc[b : b + m]
            pos[c] = j + m
    for i in range(ns):
        c = lin[i]
        j = pos[c]
        out[j, 0] = sub[i, 0]
        out[j, 1] = sub[i, 1]
        out[j, 2] = sub[i, 2]
        src[j] = L + i
        pos[c] = j + 1
    return out, cnt, src, changed


@njit(cache=True, nogil=True)
def xy_extent(pts):
    """(x_min, y_min, x_max, y_max, any non-finite coordinate) of C-contiguous (n >= 1, 3) points
    in one pass (the extremes only valid when every value is finite)."""
    return _extent(pts, pts.view(np.uint64))
