"""Hashes of the compiled kernels: the 64-bit mixer, the counter-based random generator seeded per
cell from ``(seed, kx, ky)``, and the content hashes / signatures of a cell's points.

A cell's generator depends only on the seed and its lattice keys, so a cell's RANSAC draws (and
therefore its fit) do not depend on which other cells are computed with it or in which order.
"""

from __future__ import annotations

import numpy as np
from numba import njit

C1 = np.uint64(0x9E3779B97F4A7C15)
C2 = np.uint64(0xBF58476D1CE4E5B9)
C3 = np.uint64(0x94D049BB133111EB)
_M32 = 0xFFFFFFFF
_M21 = np.uint64(0x1FFFFF)


@njit(cache=True, inline="always")
def mix(z):
    z = (z ^ (z >> np.uint64(30))) * C2
    z = (z ^ (z >> np.uint64(27))) * C3
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def cell_state(seed, kx, ky):
    s = mix(np.uint64(seed) * C1 + np.uint64(17))
    s = mix(s ^ (np.uint64(kx & _M32) * C2))
    s = mix(s ^ (np.uint64(ky & _M32) * C3))
    return s


@njit(cache=True, inline="always")
def draw3(state, un):
    """Three indices in [0, n) from one 64-bit output of the counter-based generator (21 bits
    each, multiply-shift range reduction; the bias is below n / 2^21)."""
    state = state + C1
    r = mix(state)
    s21 = np.uint64(21)
    i1 = np.int64(((r & _M21) * un) >> s21)
    i2 = np.int64((((r >> s21) & _M21) * un) >> s21)
    i3 = np.int64((((r >> np.uint64(42)) & _M21) * un) >> s21)
    return state, i1, i2, i3


@njit(cache=True)
def cell_hashes(ptsu, rstart, rbeg, rend, pts_z, zref, cell_min_mode, cut):
    """A 64-bit hash of each cell's selected points (bits of x, y, z in order) and their count."""
    C = rstart.shape[0] - 1
    out = np.zeros(C, np.uint64)
    for c in range(C):
        zmin = np.inf
        for r in range(rstart[c], rstart[c + 1]):
            for i in range(rbeg[r], rend[r]):
                if pts_z[i] < zmin:
                    zmin = pts_z[i]
        zmax = (zmin if cell_min_mode else zref[c]) + cut
        h = np.uint64(1469598103934665603)
        cnt = np.uint64(0)
        for r in range(rstart[c], rstart[c + 1]):
            for i in range(rbeg[r], rend[r]):
                if pts_z[i] <= zmax:
                    h = mix(h ^ ptsu[i, 0]) + C1
                    h = mix(h ^ ptsu[i, 1]) + C2
                    h = mix(h ^ ptsu[i, 2]) + C3
                    cnt += np.uint64(1)
        out[c] = mix(h ^ cnt)
    return out


@njit(cache=True, nogil=True)
def cell_signatures(pts, starts):
    """Per cell of a sorted cloud: (signature, zmin, zmax). The signature is a 64-bit hash of the
    cell's points (bits of x, y, z, in order) and their count: equal signatures mean the same
    points in the same order (up to 2^-64 collisions); 0 for an empty cell."""
    C = starts.shape[0] - 1
    sig = np.zeros(C, np.uint64)
    zlo = np.full(C, np.inf)
    zhi = np.full(C, -np.inf)
    u = pts.view(np.uint64)
    for c in range(C):
        if starts[c + 1] > starts[c]:
            _signature(pts, u, starts[c], starts[c + 1], c, sig, zlo, zhi)
    return sig, zlo, zhi


@njit(cache=True, nogil=True)
def _signature(pts, u, b, e, c, sig, zlo, zhi):
    """Cell ``c``'s signature and z range from its points ``b:e`` (at least one) into the arrays."""
    h = np.uint64(1469598103934665603)
    lo = np.inf
    hi = -np.inf
    for i in range(b, e):
        h = mix(h ^ (u[i, 0] * C1 + u[i, 1] * C2 + u[i, 2] * C3))
        z = pts[i, 2]
        lo = min(lo, z)
        hi = max(hi, z)
    sig[c] = mix(h ^ np.uint64(e - b)) | np.uint64(1)
    zlo[c] = lo
    zhi[c] = hi


@njit(cache=True, nogil=True)
def cell_signatures_update(pts, starts, changed, sig, zlo, zhi):
    """:func:`cell_signatures` of the cells where ``changed`` is set, written into ``sig``,
    ``zlo``, ``zhi`` in place (the other cells keep theirs)."""
    u = pts.view(np.uint64)
    for c in range(starts.shape[0] - 1):
        if not changed[c]:
            continue
        b = starts[c]
        e = starts[c + 1]
        if e == b:
            sig[c] = np.uint64(0)
            zlo[c] = np.inf
            zhi[c] = -np.inf
        else:
            _signature(pts, u, b, e, c, sig, zlo, zhi)
