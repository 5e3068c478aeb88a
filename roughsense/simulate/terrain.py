"""Synthetic terrains: heightfields, hidden mechanical response, ground truth, a path to drive.

A :class:`Terrain` is a float64 heightfield ``heights[row = y, col = x]`` on a regular grid
(spacing ``spacing`` [m], first sample at ``origin``), plus what the LiDAR cannot see:

- ``gain`` — a per-location *response gain* [-] of the ground: how much of the small-scale
  relief a wheel actually transmits into the body (compliant sand or dust < 1, hard-packed > 1).
  It is laid out independently of the geometry, so geometry alone cannot predict vibration.
- ``labels`` / ``region_names`` — the designed geometric region of every grid sample.
- ``compliance_labels`` / ``compliance_names`` — the designed compliance zone of every sample
  (0 = none).
- ``extra_meshes`` — geometry the LiDAR sees but the rover does not drive (tunnel walls and
  ceiling), as ``(vertices (n, 3) float64, triangles (m, 3) int)``.
- ``floor_mask`` — where the drivable floor is (False beyond the mine's walls).
- ``path`` — the (x, y) polyline the rover follows [m], starting at the map origin (0, 0).

Kinds of ground, built by :func:`make_terrain` (seeded and deterministic):

``lunalab``  lunar analogue regolith: gentle undulation, fine texture, scattered and dense rock
             fields (rocks 2-20 cm across), a crater field with raised rims; a loose-dust zone
             (compliant) over half of a rock field and a compacted zone (stiff).
``lakeshore`` rocky lake shore: sand with ripples, pebble and cobble fields of varying density,
             boulders off the driven line, a gentle slope to the water; a wet-sand zone
             (compliant) under a cobble field, dry loose sand (compliant) and a compacted beach.
``mine``     tunnel floor of broken rock, rubble and compacted track, inside a rough horseshoe
             tunnel (walls and ceiling as a mesh); a mud zone (compliant) under rubble and a bare
             rock slab (stiff).

Ground truth: :meth:`Terrain.true_roughness` is the RMSE of the heightfield about its
least-squares plane within each grid cell (the lattice of :mod:`roughsense.core.grid`: cell
``(kx, ky)`` covers ``[kx*res, (kx+1)*res) x [ky*res, (ky+1)*res)``), computed from the
heightfield, never from LiDAR.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from roughsense.errors import ConfigError

TERRAINS = ("lunalab", "lakeshore", "mine")


# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CellTruth:
    """Per-cell ground truth on the grid lattice: arrays ``[row = ky - ky0, col = kx - kx0]``.

    ``roughness`` [m] RMSE of the heightfield about its best-fit plane (NaN: cell not fully on
    the terrain or off the floor), ``gain`` [-] mean response gain, ``label`` dominant region
    index (-1: none), ``compliance`` dominant compliance zone (0: none), ``count`` heightfield
    samples used.
    """

    resolution: float
    index0: tuple[int, int]
    roughness: np.ndarray
    gain: np.ndarray
    label: np.ndarray
    compliance: np.ndarray
    count: np.ndarray
    region_names: tuple[str, ...]
    compliance_names: tuple[str, ...]

    @property
    def shape(self) -> tuple[int, int]:
        return self.roughness.shape

    def lookup(self, x: np.ndarray, y: np.ndarray, layer: str = "roughness") -> np.ndarray:
        """Value of ``layer`` in the cell holding each (x, y) [m]; NaN (or -1) off the grid."""
        arr = getattr(self, layer)
        kx = np.floor(np.asarray(x, float) / self.resolution).astype(np.int64) - self.index0[0]
        ky = np.floor(np.asarray(y, float) / self.resolution).astype(np.int64) - self.index0[1]
        ok = (kx >= 0) & (ky >= 0) & (kx < arr.shape[1]) & (ky < arr.shape[0])
        fill = np.nan if arr.dtype.kind == "f" else -1
        out = np.full(np.shape(kx), fill, dtype=arr.dtype if arr.dtype.kind == "f" else np.int64)
        out[ok] = arr[ky[ok], kx[ok]]
        return out


@dataclass(frozen=True)
class Terrain:
    """A heightfield terrain with hidden response gain, designed regions and a path (see module doc)."""

    name: str
    heights: np.ndarray
    origin: tuple[float, float]
    spacing: float
    gain: np.ndarray
    labels: np.ndarray
    region_names: tuple[str, ...]
    path: np.ndarray
    compliance_labels: np.ndarray | None = None
    compliance_names: tuple[str, ...] = ("none",)
    floor_mask: np.ndarray | None = None
    extra_meshes: tuple = ()
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        h = np.asarray(self.heights, dtype=np.float64)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
            raise ConfigError(
                f"terrain '{self.name}': heights must be a 2-D grid of at least 2x2, got {h.shape}"
            )
        if not np.all(np.isfinite(h)):
            raise ConfigError(f"terrain '{self.name}': heights contain NaN or inf")
        if not (self.spacing > 0):
            raise ConfigError(f"terrain '{self.name}': spacing = {self.spacing}: expected > 0 m")
        for nm in ("gain", "labels"):
            if np.shape(getattr(self, nm)) != h.shape:
                raise ConfigError(
                    f"terrain '{self.name}': {nm} shape {np.shape(getattr(self, nm))} != heights {h.shape}"
                )
        object.__setattr__(self, "heights", h)
        if self.compliance_labels is None:
            object.__setattr__(self, "compliance_labels", np.zeros(h.shape, np.int16))
        if self.floor_mask is None:
            object.__setattr__(self, "floor_mask", np.ones(h.shape, bool))
        p = np.asarray(self.path, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2:
            raise ConfigError(f"terrain '{self.name}': path must be (n >= 2, 2) x, y points, got {p.shape}")
        object.__setattr__(self, "path", p)

    # -- geometry ---------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) [m] of the sample grid."""
        ny, nx = self.heights.shape
        x0, y0 = self.origin
        return (x0, x0 + (nx - 1) * self.spacing, y0, y0 + (ny - 1) * self.spacing)

    def xy(self) -> tuple[np.ndarray, np.ndarray]:
        """1-D sample coordinates (x [nx], y [ny]) [m]."""
        ny, nx = self.heights.shape
        return (self.origin[0] + self.spacing * np.arange(nx), self.origin[1] + self.spacing * np.arange(ny))

    def _bilinear(self, grid: np.ndarray, x, y) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        ny, nx = grid.shape
        fx = np.clip((x - self.origin[0]) / self.spacing, 0.0, nx - 1.000001)
        fy = np.clip((y - self.origin[1]) / self.spacing, 0.0, ny - 1.000001)
        ix = fx.astype(np.int64)
        iy = fy.astype(np.int64)
        ax = fx - ix
        ay = fy - iy
        g00 = grid[iy, ix]
        g01 = grid[iy, ix + 1]
        g10 = grid[iy + 1, ix]
        g11 = grid[iy + 1, ix + 1]
        return (g00 * (1 - ax) + g01 * ax) * (1 - ay) + (g10 * (1 - ax) + g11 * ax) * ay

    def height_at(self, x, y) -> np.ndarray:
        """Ground height [m] at (x, y) by bilinear interpolation (clamped at the edges)."""
        return self._bilinear(self.heights, x, y)

    def gain_at(self, x, y) -> np.ndarray:
        """Response gain [-] at (x, y) by bilinear interpolation."""
        return self._bilinear(self.gain, x, y)

    def label_at(self, x, y) -> np.ndarray:
        """Designed region index at (x, y) (nearest sample)."""
        ix, iy = self._nearest(x, y)
        return self.labels[iy, ix]

    def compliance_at(self, x, y) -> np.ndarray:
        ix, iy = self._nearest(x, y)
        return self.compliance_labels[iy, ix]

    def _nearest(self, x, y):
        ny, nx = self.heights.shape
        ix = np.clip(np.rint((np.asarray(x, float) - self.origin[0]) / self.spacing), 0, nx - 1).astype(
            np.int64
        )
        iy = np.clip(np.rint((np.asarray(y, float) - self.origin[1]) / self.spacing), 0, ny - 1).astype(
            np.int64
        )
        return ix, iy

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """The heightfield as a triangle mesh: vertices (ny*nx, 3) float64, triangles (m, 3) uint32."""
        xs, ys = self.xy()
        ny, nx = self.heights.shape
        X, Y = np.meshgrid(xs, ys)
        V = np.column_stack([X.ravel(), Y.ravel(), self.heights.ravel()])
        idx = np.arange(ny * nx, dtype=np.uint32).reshape(ny, nx)
        a = idx[:-1, :-1].ravel()
        b = idx[:-1, 1:].ravel()
        c = idx[1:, :-1].ravel()
        d = idx[1:, 1:].ravel()
        T = np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])])
        return V, T

    # -- ground truth -----------------------------------------------------------------------
    def true_roughness(self, resolution: float = 0.25, min_fill: float = 0.9) -> CellTruth:
        """Per-cell truth on the lattice of :mod:`roughsense.core.grid` (see :class:`CellTruth`).

        Roughness is the RMSE [m] of the heightfield samples of a cell about their least-squares
        plane ``z = a x + b y + c``. Cells with fewer than ``min_fill`` of a full cell's samples,
        or with any sample off the floor, are NaN.
        """
        if not resolution > 0:
            raise ConfigError(f"resolution = {resolution}: expected > 0 m")
        xs, ys = self.xy()
        kx = np.floor(xs / resolution + 1e-9).astype(np.int64)
        ky = np.floor(ys / resolution + 1e-9).astype(np.int64)
        kx0, ky0 = int(kx[0]), int(ky[0])
        ncx = int(kx[-1] - kx0 + 1)
        ncy = int(ky[-1] - ky0 + 1)
        cid = ((ky - ky0)[:, None] * ncx + (kx - kx0)[None, :]).ravel()
        n = ncx * ncy
        # coordinates relative to each cell's corner keep the normal equations well conditioned
        X = (xs[None, :] - kx[None, :] * resolution).repeat(len(ys), 0).ravel()
        Y = (ys[:, None] - ky[:, None] * resolution).repeat(len(xs), 1).ravel()
        Z = self.heights.ravel()

        def s(w):
            return np.bincount(cid, weights=w, minlength=n)

        cnt = np.bincount(cid, minlength=n).astype(np.float64)
        zm = s(Z) / np.maximum(cnt, 1)
        Zc = Z - zm[cid]
        Sx, Sy = s(X), s(Y)
        Sxx, Syy, Sxy = s(X * X), s(Y * Y), s(X * Y)
        Sxz, Syz, Szz = s(X * Zc), s(Y * Zc), s(Zc * Zc)
        A = np.empty((n, 3, 3))
        A[:, 0] = np.stack([Sxx, Sxy, Sx], 1)
        A[:, 1] = np.stack([Sxy, Syy, Sy], 1)
        A[:, 2] = np.stack([Sx, Sy, cnt], 1)
        rhs = np.stack([Sxz, Syz, np.zeros(n)], 1)
        full = (resolution / self.spacing) ** 2
        ok = cnt >= max(3.0, min_fill * full)
        coef = np.zeros((n, 3))
        coef[ok] = np.linalg.solve(A[ok], rhs[ok][..., None])[..., 0]
        # residual sum of squares = Szz - coef . rhs (least squares identity)
        rss = Szz - np.einsum("ij,ij->i", coef, rhs)
        rmse = np.sqrt(np.maximum(rss, 0.0) / np.maximum(cnt, 1))
        rmse[~ok] = np.nan
        floor_all = np.bincount(cid, weights=(~self.floor_mask).ravel().astype(float), minlength=n) == 0
        rmse[~floor_all] = np.nan
        gain = s(self.gain.ravel()) / np.maximum(cnt, 1)
        gain[~ok] = np.nan
        label = _mode(cid, self.labels.ravel().astype(np.int64), n, len(self.region_names))
        comp = _mode(cid, self.compliance_labels.ravel().astype(np.int64), n, len(self.compliance_names))
        label[~ok] = -1
        comp[~ok] = -1
        shp = (ncy, ncx)
        return CellTruth(
            resolution,
            (kx0, ky0),
            rmse.reshape(shp),
            gain.reshape(shp),
            label.reshape(shp),
            comp.reshape(shp),
            cnt.reshape(shp).astype(np.int64),
            self.region_names,
            self.compliance_names,
        )


def _mode(cid: np.ndarray, lab: np.ndarray, n: int, k: int) -> np.ndarray:
    k = max(k, int(lab.max()) + 1 if lab.size else 1)
    counts = np.bincount(cid * k + lab, minlength=n * k).reshape(n, k)
    return counts.argmax(1).astype(np.int64)


# --------------------------------------------------------------------------------------------
# building blocks (all take an explicit numpy Generator)


def smooth_field(
    shape: tuple[int, int], spacing: float, corr: float, sigma: float, rng: np.random.Generator
) -> np.ndarray:
    """Gaussian random field [m]: white noise low-passed with a Gaussian of std ``corr`` [m]
    (FFT, periodic), scaled to standard deviation ``sigma``."""
    w = rng.standard_normal(shape)
    ky = np.fft.fftfreq(shape[0], d=spacing)
    kx = np.fft.rfftfreq(shape[1], d=spacing)
    k2 = ky[:, None] ** 2 + kx[None, :] ** 2
    F = np.fft.rfft2(w) * np.exp(-2.0 * (math.pi * corr) ** 2 * k2)
    f = np.fft.irfft2(F, s=shape)
    sd = f.std()
    return f * (sigma / sd) if sd > 0 else f


def _power_law(rng, n, lo, hi, exponent):
    """n samples of a power-law size distribution p(r) ~ r^-exponent on [lo, hi]."""
    u = rng.random(n)
    if abs(exponent - 1.0) < 1e-9:
        return lo * (hi / lo) ** u
    a = 1.0 - exponent
    return (lo**a + u * (hi**a - lo**a)) ** (1.0 / a)


def stamp_rocks(layer: np.ndarray, origin, spacing, cx, cy, radius, height, aspect, angle, sharpness) -> None:
    """Max-combine ellipsoidal rock caps into ``layer`` (in place).

    Each rock: semi-axes ``radius`` and ``radius * aspect`` [m] rotated by ``angle`` [rad],
    exposed height ``height`` [m], profile ``height * (1 - rho^2) ** sharpness``.
    """
    ny, nx = layer.shape
    x0, y0 = origin
    for i in range(len(cx)):
        r = radius[i]
        i0 = max(int((cx[i] - r - x0) / spacing), 0)
        i1 = min(int((cx[i] + r - x0) / spacing) + 2, nx)
        j0 = max(int((cy[i] - r - y0) / spacing), 0)
        j1 = min(int((cy[i] + r - y0) / spacing) + 2, ny)
        if i0 >= i1 or j0 >= j1:
            continue
        gx = x0 + spacing * np.arange(i0, i1) - cx[i]
        gy = y0 + spacing * np.arange(j0, j1) - cy[i]
        c, s = math.cos(angle[i]), math.sin(angle[i])
        u = gx[None, :] * c + gy[:, None] * s
        v = -gx[None, :] * s + gy[:, None] * c
        rho2 = (u / r) ** 2 + (v / (r * aspect[i])) ** 2
        cap = height[i] * np.clip(1.0 - rho2, 0.0, None) ** sharpness[i]
        sub = layer[j0:j1, i0:i1]
        np.maximum(sub, cap, out=sub)


def add_craters(h: np.ndarray, origin, spacing, cx, cy, radius, depth_ratio=0.15, rim_ratio=0.04) -> None:
    """Add bowl-shaped craters with raised rims (in place): inside ``-D (1 - rho^2)``, a Gaussian
    rim of height ``rim_ratio * R`` at rho = 1 and a decaying ejecta apron outside."""
    ny, nx = h.shape
    x0, y0 = origin
    for i in range(len(cx)):
        R = radius[i]
        ext = 2.0 * R
        i0 = max(int((cx[i] - ext - x0) / spacing), 0)
        i1 = min(int((cx[i] + ext - x0) / spacing) + 2, nx)
        j0 = max(int((cy[i] - ext - y0) / spacing), 0)
        j1 = min(int((cy[i] + ext - y0) / spacing) + 2, ny)
        if i0 >= i1 or j0 >= j1:
            continue
        gx = x0 + spacing * np.arange(i0, i1) - cx[i]
        gy = y0 + spacing * np.arange(j0, j1) - cy[i]
        rho = np.sqrt(gx[None, :] ** 2 + gy[:, None] ** 2) / R
        D = depth_ratio * R
        H = rim_ratio * R
        bowl = np.where(rho < 1.0, -D * (1.0 - rho**2), 0.0)
        rim = np.where(
            rho < 1.0, H * np.exp(-(((rho - 1.0) / 0.15) ** 2)), H * np.exp(-(((rho - 1.0) / 0.35) ** 2))
        )
        h[j0:j1, i0:i1] += bowl + rim


@dataclass(frozen=True)
class RegionSpec:
    """One designed region: a band ``x0 <= x < x1`` (boundaries wavy in y) and its ground recipe.

    Recipe keys (all optional): ``texture`` [m] std of fine relief (corr ``texture_corr`` [m]);
    ``rocks`` [1/m^2] density of rocks of radius ``rock_r`` = (lo, hi) [m] (power law),
    exposed height fraction ``rock_h`` = (lo, hi); ``craters`` [1/m^2] of radius ``crater_r``;
    ``ripples`` [m] amplitude of sand ripples of wavelength ``ripple_len`` [m].
    """

    name: str
    x0: float
    x1: float
    recipe: dict


@dataclass(frozen=True)
class ZoneSpec:
    """A compliance zone: rectangle [x0, x1] x [y0, y1] with soft edges (``edge`` [m]), gain [-]."""

    name: str
    x0: float
    x1: float
    y0: float
    y1: float
    gain: float
    edge: float = 0.15


def _band_labels(X, Y, regions, rng):
    lab = np.zeros(X.shape, np.int16)
    for k, reg in enumerate(regions[1:], start=1):
        ph = rng.uniform(0, 2 * math.pi)
        xb = reg.x0 + 0.25 * np.sin(2 * math.pi * Y / 4.0 + ph)
        lab[X >= xb] = k
    return lab


def _soft_box(X, Y, z: ZoneSpec):
    def ramp(a, lo, hi, e):
        return np.clip((a - lo) / e + 0.5, 0, 1) * np.clip((hi - a) / e + 0.5, 0, 1)

    return ramp(X, z.x0, z.x1, 2 * z.edge) * ramp(Y, z.y0, z.y1, 2 * z.edge)


def build_terrain(
    name: str,
    regions: list[RegionSpec],
    zones: list[ZoneSpec],
    path: np.ndarray,
    extent: tuple[float, float, float, float],
    spacing: float,
    rng: np.random.Generator,
    undulation: tuple[float, float] = (0.05, 1.5),
    slope: tuple[float, float] = (0.0, 0.0),
    keep_clear: float = 0.0,
    boulders: tuple = (),
    gain_noise: float = 0.05,
) -> Terrain:
    """Assemble a terrain from region and zone specs (used by :func:`make_terrain`).

    ``undulation`` = (std [m], correlation [m]) of the large-scale relief; ``slope`` = (dz/dx,
    dz/dy); ``boulders`` = (density [1/m^2], (r_lo, r_hi) [m]) placed at least ``keep_clear`` [m]
    from the path; ``gain_noise`` relative std of a smooth random variation of the gain.
    """
    x_min, x_max, y_min, y_max = extent
    nx = int(round((x_max - x_min) / spacing)) + 1
    ny = int(round((y_max - y_min) / spacing)) + 1
    xs = x_min + spacing * np.arange(nx)
    ys = y_min + spacing * np.arange(ny)
    X, Y = np.meshgrid(xs, ys)
    shape = (ny, nx)
    labels = _band_labels(X, Y, regions, rng)
    h = smooth_field(shape, spacing, undulation[1], undulation[0], rng) + slope[0] * X + slope[1] * Y
    rock_layer = np.zeros(shape)
    area = (x_max - x_min) * (y_max - y_min)
    for k, reg in enumerate(regions):
        r = reg.recipe
        mask = labels == k
        if not mask.any():
            continue
        if r.get("texture", 0) > 0:
            tex = smooth_field(shape, spacing, r.get("texture_corr", 0.03), r["texture"], rng)
            h += np.where(mask, tex, 0.0)
        if r.get("ripples", 0) > 0:
            lam = r.get("ripple_len", 0.12)
            th = rng.uniform(-0.4, 0.4) + math.pi / 2
            phase = smooth_field(shape, spacing, 0.5, 1.5, rng)
            rip = r["ripples"] * np.sin(2 * math.pi * (X * math.cos(th) + Y * math.sin(th)) / lam + phase)
            h += np.where(mask, rip, 0.0)
        bx0, bx1 = reg.x0 - 0.5, reg.x1 + 0.5
        barea = (bx1 - bx0) * (y_max - y_min)
        if r.get("craters", 0) > 0:
            n = rng.poisson(r["craters"] * barea)
            cx = rng.uniform(bx0, bx1, n)
            cy = rng.uniform(y_min, y_max, n)
            keep = (
                labels[
                    np.clip(((cy - y_min) / spacing).astype(int), 0, ny - 1),
                    np.clip(((cx - x_min) / spacing).astype(int), 0, nx - 1),
                ]
                == k
            )
            R = _power_law(rng, n, *r.get("crater_r", (0.3, 1.2)), 2.5)
            add_craters(h, (x_min, y_min), spacing, cx[keep], cy[keep], R[keep])
        if r.get("rocks", 0) > 0:
            n = rng.poisson(r["rocks"] * barea)
            cx = rng.uniform(bx0, bx1, n)
            cy = rng.uniform(y_min, y_max, n)
            keep = (
                labels[
                    np.clip(((cy - y_min) / spacing).astype(int), 0, ny - 1),
                    np.clip(((cx - x_min) / spacing).astype(int), 0, nx - 1),
                ]
                == k
            )
            rad = _power_law(rng, n, *r.get("rock_r", (0.01, 0.1)), r.get("rock_exp", 2.0))
            hf = rng.uniform(*r.get("rock_h", (0.5, 0.9)), n)
            asp = rng.uniform(0.6, 1.0, n)
            ang = rng.uniform(0, math.pi, n)
            sharp = rng.uniform(0.5, 0.8, n)
            stamp_rocks(
                rock_layer,
                (x_min, y_min),
                spacing,
                cx[keep],
                cy[keep],
                rad[keep],
                rad[keep] * hf[keep],
                asp[keep],
                ang[keep],
                sharp[keep],
            )
    if boulders:
        dens, (rlo, rhi) = boulders
        n = rng.poisson(dens * area)
        cx = rng.uniform(x_min, x_max, n)
        cy = rng.uniform(y_min, y_max, n)
        d = _distance_to_path(cx, cy, path)
        rad = _power_law(rng, n, rlo, rhi, 2.0)
        keep = d > keep_clear + rad
        hf = rng.uniform(0.5, 0.8, n)
        stamp_rocks(
            rock_layer,
            (x_min, y_min),
            spacing,
            cx[keep],
            cy[keep],
            rad[keep],
            rad[keep] * hf[keep],
            rng.uniform(0.6, 1.0, n)[keep],
            rng.uniform(0, math.pi, n)[keep],
            rng.uniform(0.4, 0.7, n)[keep],
        )
    h += rock_layer
    gain = np.ones(shape)
    comp = np.zeros(shape, np.int16)
    for k, z in enumerate(zones, start=1):
        m = _soft_box(X, Y, z)
        gain += (z.gain - 1.0) * m
        comp[m >= 0.5] = k
    if gain_noise > 0:
        gain *= 1.0 + smooth_field(shape, spacing, 0.8, gain_noise, rng)
    names = tuple(dict.fromkeys(r.name for r in regions))  # a recipe may repeat along the path
    band_to_name = np.array([names.index(r.name) for r in regions], np.int16)
    terr = Terrain(
        name,
        h,
        (x_min, y_min),
        spacing,
        gain,
        band_to_name[labels],
        names,
        path,
        comp,
        ("none",) + tuple(z.name for z in zones),
    )
    # the map frame starts at the rover's first pose: ground height 0 at the path's start
    h -= float(terr.height_at(path[0, 0], path[0, 1]))
    return terr


def _distance_to_path(x, y, path):
    d = np.full(len(x), np.inf)
    for k in range(0, len(path), 5):
        d = np.minimum(d, np.hypot(x - path[k, 0], y - path[k, 1]))
    return d


def s_curve(x_end: float, amplitude: float, wavelength: float, step: float = 0.01) -> np.ndarray:
    """Path y = amplitude * (1 - cos(2 pi x / wavelength)) from (0, 0) to x_end, sampled every ~step m."""
    x = np.arange(0.0, x_end + 1e-9, step)
    return np.column_stack([x, amplitude * (1.0 - np.cos(2 * math.pi * x / wavelength))])


# --------------------------------------------------------------------------------------------
def make_terrain(
    kind: str = "lunalab", seed: int = 0, spacing: float = 0.02, length: float = 22.0
) -> Terrain:
    """One of :data:`TERRAINS`, seeded. ``length`` [m] is the x extent of the driven path."""
    if kind not in TERRAINS:
        raise ConfigError(f"terrain = {kind!r}: expected one of {', '.join(map(repr, TERRAINS))}")
    if not (0.005 <= spacing <= 0.1):
        raise ConfigError(f"terrain spacing = {spacing}: expected 0.005 to 0.1 m")
    if not (2.0 <= length <= 60.0):
        raise ConfigError(f"terrain path length = {length}: expected 2 to 60 m")
    rng = np.random.default_rng([seed, TERRAINS.index(kind), 7])
    return {"lunalab": _lunalab, "lakeshore": _lakeshore, "mine": _mine}[kind](rng, spacing, length)


def _scale(bands, length):
    """Band edges designed for a 22 m path, stretched to ``length``."""
    f = length / 22.0
    return [
        RegionSpec(n, a * f if a > -2 else a, b * f if b < 24 else length + 3.0, r) for n, a, b, r in bands
    ]


def _lunalab(rng, spacing, length):
    smooth = {"texture": 0.003, "texture_corr": 0.04}
    regions = _scale(
        [
            ("smooth regolith", -3.0, 3.0, smooth),
            ("sparse rocks", 3.0, 6.5, {**smooth, "rocks": 8.0, "rock_r": (0.015, 0.07)}),
            (
                "crater field",
                6.5,
                10.5,
                {**smooth, "craters": 0.7, "crater_r": (0.25, 1.0), "rocks": 3.0, "rock_r": (0.015, 0.06)},
            ),
            ("rock field", 10.5, 14.0, {**smooth, "rocks": 45.0, "rock_r": (0.02, 0.10), "rock_exp": 1.5}),
            ("smooth regolith", 14.0, 17.0, smooth),
            ("rock field", 17.0, 21.5, {**smooth, "rocks": 45.0, "rock_r": (0.02, 0.10), "rock_exp": 1.5}),
            ("sparse rocks", 21.5, 25.0, {**smooth, "rocks": 8.0, "rock_r": (0.015, 0.07)}),
        ],
        length,
    )
    f = length / 22.0
    zones = [
        ZoneSpec("compacted regolith (stiff)", 3.2 * f, 6.3 * f, -6.0, 8.0, 1.6),
        ZoneSpec("loose dust (compliant)", 19.25 * f, 21.5 * f, -6.0, 8.0, 0.4),
    ]
    path = s_curve(length, 0.8, 11.0 * f)
    return build_terrain(
        "lunalab", regions, zones, path, (-3.0, length + 3.0, -5.0, 7.0), spacing, rng, undulation=(0.04, 1.5)
    )


def _lakeshore(rng, spacing, length):
    sand = {"texture": 0.002, "texture_corr": 0.05, "ripples": 0.003, "ripple_len": 0.14}
    regions = _scale(
        [
            ("rippled sand", -3.0, 2.5, sand),
            (
                "pebbles",
                2.5,
                6.0,
                {"texture": 0.003, "rocks": 160.0, "rock_r": (0.01, 0.035), "rock_h": (0.4, 0.7)},
            ),
            ("cobbles", 6.0, 9.5, {"texture": 0.003, "rocks": 20.0, "rock_r": (0.03, 0.11)}),
            ("rippled sand", 9.5, 12.5, {**sand, "rocks": 1.0, "rock_r": (0.01, 0.04)}),
            ("dense cobbles", 12.5, 17.0, {"texture": 0.003, "rocks": 40.0, "rock_r": (0.03, 0.12)}),
            ("pebbles and cobbles", 17.0, 20.5, {"texture": 0.003, "rocks": 70.0, "rock_r": (0.012, 0.08)}),
            (
                "pebbles",
                20.5,
                25.0,
                {"texture": 0.003, "rocks": 160.0, "rock_r": (0.01, 0.035), "rock_h": (0.4, 0.7)},
            ),
        ],
        length,
    )
    f = length / 22.0
    zones = [
        ZoneSpec("dry loose sand (compliant)", -3.0, 2.5 * f, -6.0, 8.0, 0.6),
        ZoneSpec("wet sand matrix (compliant)", 14.75 * f, 17.0 * f, -6.0, 8.0, 0.45),
        ZoneSpec("compacted beach (stiff)", 17.0 * f, 20.5 * f, -6.0, 8.0, 1.4),
    ]
    path = s_curve(length, -0.7, 12.0 * f)
    return build_terrain(
        "lakeshore",
        regions,
        zones,
        path,
        (-3.0, length + 3.0, -6.0, 6.0),
        spacing,
        rng,
        undulation=(0.05, 2.0),
        slope=(0.0, -0.03),
        keep_clear=1.0,
        boulders=(0.08, (0.2, 0.5)),
    )


def _mine(rng, spacing, length):
    track = {"texture": 0.004, "texture_corr": 0.03, "rocks": 2.0, "rock_r": (0.01, 0.04)}
    regions = _scale(
        [
            ("compacted track", -3.0, 3.0, track),
            (
                "broken rock",
                3.0,
                7.5,
                {"texture": 0.008, "texture_corr": 0.05, "rocks": 20.0, "rock_r": (0.02, 0.10)},
            ),
            ("compacted track", 7.5, 11.5, track),
            (
                "rubble",
                11.5,
                17.0,
                {"texture": 0.010, "texture_corr": 0.06, "rocks": 35.0, "rock_r": (0.03, 0.13)},
            ),
            (
                "broken rock",
                17.0,
                21.0,
                {"texture": 0.008, "texture_corr": 0.05, "rocks": 20.0, "rock_r": (0.02, 0.10)},
            ),
            ("compacted track", 21.0, 25.0, track),
        ],
        length,
    )
    f = length / 22.0
    zones = [
        ZoneSpec("bare rock slab (stiff)", 5.25 * f, 7.5 * f, -6.0, 8.0, 1.5),
        ZoneSpec("mud (compliant)", 14.25 * f, 17.0 * f, -6.0, 8.0, 0.4),
    ]
    amp, lam = 0.8, 20.0 * f
    path = s_curve(length, amp, lam)
    extent = (-3.0, length + 3.0, -3.5, 5.0)
    terr = build_terrain("mine", regions, zones, path, extent, spacing, rng, undulation=(0.03, 2.0))
    half_width, wall_h, crown = 2.0, 1.7, 1.0
    xs, ys = terr.xy()
    yc = amp * (1.0 - np.cos(2 * math.pi * xs / lam))
    floor = np.abs(ys[:, None] - yc[None, :]) < half_width - 0.1
    verts, tris = tunnel_mesh(
        xs[0],
        xs[-1],
        lambda x: amp * (1.0 - np.cos(2 * math.pi * x / lam)),
        lambda x, y: terr.height_at(x, y),
        half_width,
        wall_h,
        crown,
        rng,
    )
    return Terrain(
        "mine",
        terr.heights,
        terr.origin,
        terr.spacing,
        terr.gain,
        terr.labels,
        terr.region_names,
        path,
        terr.compliance_labels,
        terr.compliance_names,
        floor,
        ((verts, tris),),
        {"tunnel": {"half_width": half_width, "wall_height": wall_h, "crown": crown}},
    )


def tunnel_mesh(
    x0, x1, centre, floor_height, half_width, wall_h, crown, rng, step=0.05, rough=(0.06, 0.4, 0.015)
) -> tuple[np.ndarray, np.ndarray]:
    """A rough horseshoe tunnel swept along x: vertical walls ``wall_h`` [m] high topped by an
    elliptic arch rising ``crown`` [m], walls reaching 0.3 m below the floor. ``rough`` = (std [m],
    correlation [m], fine std [m]) of the radial displacement (blasted rock)."""
    xs = np.arange(x0, x1 + 1e-9, step)
    # profile: left wall bottom -> top -> arch -> right wall top -> bottom, as (y, z) with normals
    nwall = int(math.ceil((wall_h + 0.3) / step))
    zw = np.linspace(-0.3, wall_h, nwall)
    arch_len = math.pi * math.sqrt((half_width**2 + crown**2) / 2)
    na = int(math.ceil(arch_len / step))
    phi = np.linspace(math.pi, 0.0, na)[1:-1]
    prof_y = np.concatenate(
        [np.full(nwall, -half_width), half_width * np.cos(phi), np.full(nwall, half_width)]
    )
    prof_z = np.concatenate([zw, wall_h + crown * np.sin(phi), zw[::-1]])
    ny_ = np.concatenate([np.full(nwall, -1.0), np.cos(phi), np.full(nwall, 1.0)])
    nz_ = np.concatenate([np.zeros(nwall), np.sin(phi) * half_width / crown, np.zeros(nwall)])
    nn = np.hypot(ny_, nz_)
    ny_, nz_ = ny_ / nn, nz_ / nn
    npf = len(prof_y)
    disp = smooth_field((len(xs), npf), step, rough[1], rough[0], rng) + smooth_field(
        (len(xs), npf), step, 0.06, rough[2], rng
    )
    disp = np.abs(disp)  # blasted rock bulges outwards from the nominal profile only
    yc = centre(xs)
    zf = floor_height(xs, yc)
    Y = yc[:, None] + prof_y[None, :] + disp * ny_[None, :]
    Z = zf[:, None] + prof_z[None, :] + disp * nz_[None, :]
    Xg = np.repeat(xs[:, None], npf, 1)
    V = np.column_stack([Xg.ravel(), Y.ravel(), Z.ravel()])
    idx = np.arange(len(xs) * npf, dtype=np.uint32).reshape(len(xs), npf)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    T = np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])])
    return V, T
