"""The windowed fit cache of the local predictor (its hot path): one compiled call per update
checks the window's cells against cached fits by (signature, selected-point count), refits only
the cells that changed, and fills sparse cells from cached coarse cells."""

from __future__ import annotations

import numpy as np
from numba import njit

from roughsense.core.kernels.hashing import C1, mix
from roughsense.core.kernels.planefit import empty_fits, fit_one
from roughsense.core.layers import Status


@njit(cache=True, inline="always")
def count_below(pts, b, e, zlo, zhi, zlim):
    """Points of the range [b, e) with z <= zlim (from the cell's z bounds when they decide it)."""
    if e == b or zlo > zlim:
        return 0
    if zhi <= zlim:
        return e - b
    k = 0
    for i in range(b, e):
        if pts[i, 2] <= zlim:
            k += 1
    return k


@njit(cache=True)
def _gather(pts, rb, re, nr, zlim, buf):
    """The points of ranges rb[:nr]..re[:nr] with z <= zlim, in order, into buf (grown if needed)."""
    tot = 0
    for r in range(nr):
        tot += re[r] - rb[r]
    if buf.shape[0] < tot:
        buf = np.empty((tot, 3))
    m = 0
    for r in range(nr):
        for i in range(rb[r], re[r]):
            if pts[i, 2] <= zlim:
                buf[m, 0] = pts[i, 0]
                buf[m, 1] = pts[i, 1]
                buf[m, 2] = pts[i, 2]
                m += 1
    return m, buf


@njit(cache=True, inline="always")
def _copy_row(src, i, dst, j):
    dst[0][j] = src[0][i]
    dst[1][j] = src[1][i]
    dst[2][j] = src[2][i]
    dst[3][j, 0] = src[3][i, 0]
    dst[3][j, 1] = src[3][i, 1]
    dst[3][j, 2] = src[3][i, 2]
    dst[4][j] = src[4][i]
    dst[5][j] = src[5][i]


@njit(cache=True)
def window_fits(
    pts,
    starts,
    g0,
    sig,
    zlo,
    zhi,
    w0,
    zr,
    cut,
    seed,
    iters,
    thr,
    score_points,
    min_points,
    refine,
    res,
    factor,
    fill,
    csig,
    cnsel,
    cout,
    ccsig,
    ccnsel,
    ccout,
    buf,
    sub,
):
    """Fits of the window cells ``w0 = (kx0, ky0, nx, ny)`` of a cloud binned over the rectangle
    ``g0 = (kx0, ky0, nx, ny)``, with the height cut ``z <= zr + cut``, reusing cached fits.

    The fine cache (``csig``, ``cnsel``, ``cout``: one row per cell of g0) holds the fit of a cell
    together with the signature of its points and the number that passed the cut; since the points
    under a height threshold are a nested family, (signature, count) identifies the selection, so a
    hit is exactly the fit a fresh computation would give. The coarse cache (``cc*``, one row per
    ``factor x factor`` cell of the coarse rectangle covering g0) does the same for the fill cells.
    Returns (window fits, filled, hits, misses, buf) (buf grown if a cell needed more room)."""
    gkx0, gky0, gnx, gny = g0
    wkx0, wky0, wnx, wny = w0
    C = wnx * wny
    out = empty_fits(C)
    filled = np.zeros(C, np.bool_)
    zlim = zr + cut
    hits = 0
    misses = 0
    rb = np.empty(factor * factor, np.int64)
    re = np.empty(factor * factor, np.int64)
    for wy in range(wny):
        ky = wky0 + wy
        row = ky - gky0
        for wx in range(wnx):
            kx = wkx0 + wx
            col = kx - gkx0
            w = wy * wnx + wx
            if row < 0 or row >= gny or col < 0 or col >= gnx:
                out[5][w] = Status.EMPTY
                continue
            lin = row * gnx + col
            b = starts[lin]
            e = starts[lin + 1]
            n = count_below(pts, b, e, zlo[lin], zhi[lin], zlim)
            if n < min_points:
                fit_one(buf, n, kx, ky, seed, iters, thr, score_points, min_points, refine, res, sub, out, w)
                continue
            if cnsel[lin] == n and csig[lin] == sig[lin]:
                hits += 1
            else:
                misses += 1
                rb[0] = b
                re[0] = e
                m, buf = _gather(pts, rb, re, 1, zlim, buf)
                fit_one(
                    buf, m, kx, ky, seed, iters, thr, score_points, min_points, refine, res, sub, cout, lin
                )
                csig[lin] = sig[lin]
                cnsel[lin] = n
            _copy_row(cout, lin, out, w)
    if not fill:
        return out, filled, hits, misses, buf
    ckx0 = gkx0 // factor
    cky0 = gky0 // factor
    cnx = (gkx0 + gnx - 1) // factor - ckx0 + 1
    cny = (gky0 + gny - 1) // factor - cky0 + 1
    for w in range(C):
        if out[5][w] != Status.EMPTY and out[5][w] != Status.SPARSE:
            continue
        kx = wkx0 + w % wnx
        ky = wky0 + w // wnx
        ckx = kx // factor
        cky = ky // factor
        crow = cky - cky0
        ccol = ckx - ckx0
        if crow < 0 or crow >= cny or ccol < 0 or ccol >= cnx:
            continue
        clin = crow * cnx + ccol
        # the fine children in row-major order (as CellCloud.ranges(coarse, factor) lists them)
        n = 0
        nr = 0
        h = np.uint64(0x6A09E667F3BCC909)
        for iy in range(factor):
            r = cky * factor + iy - gky0
            for ix in range(factor):
                c = ckx * factor + ix - gkx0
                s = np.uint64(0)
                if 0 <= r < gny and 0 <= c < gnx:
                    lin = r * gnx + c
                    s = sig[lin]
                    if starts[lin + 1] > starts[lin]:
                        rb[nr] = starts[lin]
                        re[nr] = starts[lin + 1]
                        nr += 1
                        n += count_below(pts, starts[lin], starts[lin + 1], zlo[lin], zhi[lin], zlim)
                h = mix(h ^ s) + C1
        if n < min_points:
            continue
        if ccnsel[clin] == n and ccsig[clin] == h:
            hits += 1
        else:
            misses += 1
            m, buf = _gather(pts, rb, re, nr, zlim, buf)
            fit_one(
                buf,
                m,
                ckx,
                cky,
                seed,
                iters,
                thr,
                score_points,
                min_points,
                refine,
                res * factor,
                sub,
                ccout,
                clin,
            )
            ccsig[clin] = h
            ccnsel[clin] = n
        if ccout[5][clin] == Status.OK:
            out[0][w] = ccout[0][clin]
            out[2][w] = ccout[2][clin]
            out[3][w, 0] = ccout[3][clin, 0]
            out[3][w, 1] = ccout[3][clin, 1]
            out[3][w, 2] = ccout[3][clin, 2]
            out[4][w] = ccout[4][clin]
            filled[w] = True
    return out, filled, hits, misses, buf
