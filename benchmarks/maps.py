"""Deterministic rover-like synthetic maps for the benchmarks.

A rover drives a smooth meandering path; its LiDAR accumulates a map that is dense along the path
and thins out with the distance ``d`` to it, like a scanner's footprint: the areal density is
``rho0 / (1 + (d / a)^2)`` points/m² (``rho0`` = 3000 /m², ``a`` = 2.5 m: ~1200 /m² at 3 m,
~170 /m² at 10 m, ~30 /m² at the 25 m range limit), so the number of points per metre of path is
fixed and a bigger map is a longer drive (0.25M points ≈ 11 m of path, 16M ≈ 720 m). The drive
meanders (its heading is a sum of three sines) but does not come back on itself, so that the
window along the first metres of the drive — where the benchmark's poses are, for every size —
holds the same density in every map: what changes with the size is only the map around it. The
points are listed in drive order (as an accumulated map lists its scans), each point spread
laterally up to 25 m.

The terrain: large-scale slopes (sines, ±0.5 m), patches of 2 m with smooth / gravel / rough
micro-relief (Gaussian z noise of 4, 10 or 25 mm), rocks (a spherical cap of 5–30 cm radius in a
quarter of the 1 m tiles) and a few bushes reaching 0.5–1.8 m above the ground (above the 1 m
height cut when the rover is near). Every random choice comes from a fixed seed: the same call
gives the same points, bit for bit.

``path_poses(path, n)`` walks the path and returns the poses at which the rover enters a new
0.25 m cell — the updates the estimator's trigger would run — one cell apart.

    >>> m = make_map(1_000_000)
    >>> m.points.shape, m.poses.shape      # ((1000000, 3), (n, 3))
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

RHO0 = 3000.0  # points/m² on the path
A = 2.5  # m, distance at which the density halves
RANGE = 25.0  # m, farthest point from the path
DS = 0.05  # m, path polyline step
SIZES = {"0.25M": 250_000, "1M": 1_000_000, "4M": 4_000_000, "16M": 16_000_000}
VERSION = 2  # bump when the generator changes (benchmark caches are keyed by it)

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_G = np.uint64(0x9E3779B97F4A7C15)


@dataclass
class BenchMap:
    points: np.ndarray  # (n, 3) float64 [m], map frame
    path: np.ndarray  # (m, 2) polyline of the drive, DS apart [m]
    poses: np.ndarray  # (k, 3) poses where the rover enters a new cell [m]
    name: str = ""


def points_per_metre() -> float:
    """Points per metre of path: twice the integral of the density profile up to RANGE."""
    return 2.0 * RHO0 * A * math.atan(RANGE / A)


def _u01(ix: np.ndarray, iy: np.ndarray, salt: int, seed: int) -> np.ndarray:
    """A uniform [0, 1) number per integer tile (ix, iy): splitmix64 of the tile key."""
    with np.errstate(over="ignore"):
        z = (ix.astype(np.int64).view(np.uint64) * _M1) ^ (iy.astype(np.int64).view(np.uint64) * _M2)
        z = z + np.uint64((seed * 1_000_003 + salt) & 0xFFFFFFFFFFFF) * _G
        z = (z ^ (z >> np.uint64(30))) * _M1
        z = (z ^ (z >> np.uint64(27))) * _M2
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def make_path(length: float, seed: int = 0) -> np.ndarray:
    """A smooth meandering drive of the given length [m] starting at the origin (DS steps)."""
    n = max(int(math.ceil(length / DS)), 2) + 1
    s = np.arange(n) * DS
    rng = np.random.default_rng([seed, 1])
    amp = rng.uniform(0.4, 0.9, 3)
    wl = rng.uniform([9.0, 23.0, 61.0], [15.0, 37.0, 97.0])
    ph = rng.uniform(0, 2 * np.pi, 3)
    heading = sum(amp[i] * np.sin(2 * np.pi * s / wl[i] + ph[i]) for i in range(3))
    xy = np.zeros((n, 2))
    xy[1:, 0] = np.cumsum(np.cos(heading[:-1]) * DS)
    xy[1:, 1] = np.cumsum(np.sin(heading[:-1]) * DS)
    return xy


def ground(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Large-scale terrain height [m] (slopes up to ~15°)."""
    return 0.3 * np.sin(x / 7.0) * np.cos(y / 9.0) + 0.15 * np.sin(x / 2.3 + y / 3.1)


def _relief(x: np.ndarray, y: np.ndarray, rng: np.random.Generator, seed: int) -> np.ndarray:
    """Micro-relief added to the ground: patch noise, rocks, bushes [m]."""
    # 2 m patches: smooth / gravel / rough
    px, py = np.floor(x / 2.0), np.floor(y / 2.0)
    u = _u01(px, py, 1, seed)
    sigma = np.where(u < 0.5, 0.004, np.where(u < 0.85, 0.010, 0.025))
    dz = rng.standard_normal(x.shape[0]) * sigma
    # 1 m tiles: a rock in a quarter of them, a bush in 1 %
    tx, ty = np.floor(x), np.floor(y)
    has = _u01(tx, ty, 2, seed)
    r = 0.05 + 0.25 * _u01(tx, ty, 3, seed)
    cx = tx + r + (1 - 2 * r) * _u01(tx, ty, 4, seed)
    cy = ty + r + (1 - 2 * r) * _u01(tx, ty, 5, seed)
    h = r * (0.3 + 0.5 * _u01(tx, ty, 6, seed))
    q = 1.0 - ((x - cx) ** 2 + (y - cy) ** 2) / (r * r)
    rock = (has < 0.25) & (q > 0)
    dz[rock] += h[rock] * np.sqrt(q[rock])
    bush = (has > 0.99) & (q > 0)
    dz[bush] += rng.uniform(0.5, 1.8, int(bush.sum())) * np.sqrt(q[bush])
    return dz


def make_points(path: np.ndarray, n: int, seed: int = 0, chunk: int = 1 << 21) -> np.ndarray:
    """n map points around the path (deterministic in (path, n, seed); generated in fixed chunks)."""
    seg = path[1:] - path[:-1]
    seglen = np.hypot(seg[:, 0], seg[:, 1])
    tang = seg / seglen[:, None]
    normal = np.c_[-tang[:, 1], tang[:, 0]]
    out = np.empty((n, 3))
    tmax = math.atan(RANGE / A)
    nseg = seg.shape[0]
    for k, a in enumerate(range(0, n, chunk)):
        b = min(n, a + chunk)
        m = b - a
        rng = np.random.default_rng([seed, 2, k])
        # chunk k covers its share of the drive, in drive order (as scans accumulate)
        t = np.sort(rng.uniform(a / n * nseg, b / n * nseg, m))
        i = t.astype(np.int64)
        f = (t - i)[:, None]
        d = A * np.tan(rng.uniform(0.0, tmax, m)) * np.where(rng.random(m) < 0.5, -1.0, 1.0)
        xy = path[i] + f * seg[i] + d[:, None] * normal[i]
        x, y = xy[:, 0], xy[:, 1]
        out[a:b, 0] = x
        out[a:b, 1] = y
        out[a:b, 2] = ground(x, y) + _relief(x, y, rng, seed)
    return out


def path_poses(path: np.ndarray, n: int, resolution: float = 0.25, start: float | None = None) -> np.ndarray:
    """The first ``n`` poses (x, y, z) at which a rover driving ``path`` enters a new cell,
    starting at arc length ``start`` [m] (default: centred on the path)."""
    kx = np.floor(path[:, 0] / resolution).astype(np.int64)
    ky = np.floor(path[:, 1] / resolution).astype(np.int64)
    change = np.flatnonzero((kx[1:] != kx[:-1]) | (ky[1:] != ky[:-1])) + 1
    if start is None:
        mid = change.size // 2
        sel = change[max(0, mid - n // 2) :][:n]
    else:
        sel = change[change * DS >= start][:n]
    p = path[sel]
    return np.c_[p, ground(p[:, 0], p[:, 1])]


def make_map(n: int, seed: int = 0, n_poses: int = 40, name: str = "") -> BenchMap:
    """A rover-like map of n points with its drive and ``n_poses`` update poses."""
    path = make_path(n / points_per_metre(), seed)
    return BenchMap(make_points(path, n, seed), path, path_poses(path, n_poses), name)
