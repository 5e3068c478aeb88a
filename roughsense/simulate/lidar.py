"""A raycast LiDAR like a Livox MID-360, and a SLAM-like accumulated map.

Rays are cast with Open3D's ``open3d.t.geometry.RaycastingScene`` against the terrain's
heightfield mesh (plus the tunnel walls and ceiling of the mine). The pattern is non-repetitive
(a 2-D low-discrepancy sequence, shifted every scan): azimuth over 360 deg, elevation uniform in
[-7, 52] deg; ranges outside [0.1, 40] m are dropped; Gaussian range noise (2 cm). Each scan is
taken from the sensor's true pose and placed in the map with the *estimated* pose, which differs
from the truth by a slowly drifting offset (an Ornstein-Uhlenbeck process of a few mm to cm and
hundredths of a degree) plus a small per-scan jitter — the localisation error of a SLAM system.
Scans are accumulated in a voxel map (centroid of the points in each cubic voxel, fixed lattice,
deterministic order) that is published periodically as a :class:`~roughsense.core.records.CloudMap`
holding the whole map so far, like RTAB-Map's ``/cloud_map``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roughsense.core.records import CloudMap
from roughsense.errors import ConfigError
from roughsense.simulate.terrain import Terrain


@dataclass(frozen=True)
class LidarParams:
    """Sensor, mounting, localisation-error and map settings (defaults: Livox MID-360 on a Leo Rover)."""

    rays_per_scan: int = 20000  #: rays per scan (the MID-360 gives 20 000 points per 0.1 s scan)
    rate: float = 10.0  #: scan rate [Hz]
    elevation_deg: tuple = (-7.0, 52.0)  #: vertical field of view [deg]
    range_m: tuple = (0.1, 40.0)  #: valid range [m]
    range_sigma: float = 0.02  #: Gaussian range noise std [m]
    mount: tuple = (0.0, 0.0, 0.30)  #: sensor origin in the base_footprint frame [m]
    voxel: float = 0.02  #: voxel edge of the accumulated map [m]
    map_max_range: float = (
        6.0  #: points farther from the sensor are not added to the map [m] (RTAB-Map's cloud_max_depth)
    )
    map_max_height: float = (
        1.5  #: points higher than this above the sensor are not added [m] (ceiling culling)
    )
    publish_period: float = 2.0  #: the map is published every this many seconds [s] ...
    publish_distance: float = 0.5  #: ... once the rover has moved this far since the last one [m]
    drift_pos: tuple = (0.008, 0.008, 0.004)  #: std of the drifting position offset x, y, z [m]
    drift_ang_deg: tuple = (0.03, 0.03, 0.1)  #: std of the drifting roll, pitch, yaw offset [deg]
    drift_tau: float = 15.0  #: correlation time of the drift [s]
    jitter_pos: float = 0.002  #: per-scan / per-pose white position error std [m]
    jitter_ang_deg: float = 0.02  #: per-scan white attitude error std [deg]

    def __post_init__(self):
        if not (isinstance(self.rays_per_scan, int) and self.rays_per_scan >= 1):
            raise ConfigError(f"lidar rays_per_scan = {self.rays_per_scan!r}: expected an integer >= 1")
        for nm in (
            "rate",
            "range_sigma",
            "voxel",
            "publish_period",
            "drift_tau",
            "map_max_range",
            "publish_distance",
            "map_max_height",
        ):
            v = getattr(self, nm)
            if not (v > 0 or (nm in ("range_sigma", "publish_distance") and v == 0)):
                raise ConfigError(f"lidar {nm} = {v!r}: expected > 0")
        lo, hi = self.elevation_deg
        if not -90 <= lo < hi <= 90:
            raise ConfigError(f"lidar elevation_deg = {self.elevation_deg}: expected -90 <= low < high <= 90")
        if not 0 <= self.range_m[0] < self.range_m[1]:
            raise ConfigError(f"lidar range_m = {self.range_m}: expected 0 <= min < max")


def rotation_rpy(roll, pitch, yaw) -> np.ndarray:
    """Rotation matrices Rz(yaw) Ry(pitch) Rx(roll) [rad], shape (..., 3, 3)."""
    roll, pitch, yaw = np.broadcast_arrays(
        np.asarray(roll, float), np.asarray(pitch, float), np.asarray(yaw, float)
    )
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    R = np.empty(roll.shape + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def ou_process(n: int, dt: float, tau: float, sigma, rng: np.random.Generator) -> np.ndarray:
    """Stationary Ornstein-Uhlenbeck samples, shape (n, len(sigma)), std ``sigma``, correlation time ``tau``."""
    sigma = np.atleast_1d(np.asarray(sigma, float))
    a = math.exp(-dt / tau)
    e = rng.standard_normal((n, len(sigma))) * sigma * math.sqrt(1 - a * a)
    out = np.empty((n, len(sigma)))
    out[0] = rng.standard_normal(len(sigma)) * sigma
    for i in range(1, n):
        out[i] = a * out[i - 1] + e[i]
    return out


class LidarScanner:
    """Casts the MID-360-like ray pattern into a terrain's scene (built once)."""

    def __init__(self, terrain: Terrain, params: LidarParams | None = None):
        import open3d as o3d

        self.params = params or LidarParams()
        self.terrain = terrain
        self._o3d = o3d
        self.scene = o3d.t.geometry.RaycastingScene()
        V, T = terrain.mesh()
        self.scene.add_triangles(o3d.core.Tensor(V.astype(np.float32)), o3d.core.Tensor(T.astype(np.uint32)))
        for Vm, Tm in terrain.extra_meshes:
            self.scene.add_triangles(
                o3d.core.Tensor(np.asarray(Vm, np.float32)), o3d.core.Tensor(np.asarray(Tm, np.uint32))
            )
        n = self.params.rays_per_scan
        # R2 low-discrepancy sequence (Roberts): well spread points in the unit square; PATTERNS
        # elevation-shifted copies are combined with a random azimuth rotation per scan
        g = 1.32471795724474602596
        i = np.arange(1, n + 1, dtype=np.float64)
        self._base = np.column_stack([np.mod(i / g, 1.0), np.mod(i / (g * g), 1.0)])
        self._sets: dict[int, np.ndarray] = {}

    PATTERNS = 16

    def _pattern(self, k: int) -> np.ndarray:
        k = k % self.PATTERNS
        if k not in self._sets:
            lo, hi = np.radians(self.params.elevation_deg)
            az = 2 * math.pi * self._base[:, 0]
            el = lo + (hi - lo) * np.mod(self._base[:, 1] + k * 0.6180339887498949, 1.0)
            ce = np.cos(el)
            self._sets[k] = np.column_stack([ce * np.cos(az), ce * np.sin(az), np.sin(el)])
        return self._sets[k]

    def directions(self, scan_index: int, azimuth: float = 0.0) -> np.ndarray:
        """Unit ray directions (n, 3) in the sensor frame of scan ``scan_index``, the pattern
        rotated by ``azimuth`` [rad] about the sensor's z axis."""
        d = self._pattern(scan_index)
        c, s = math.cos(azimuth), math.sin(azimuth)
        return np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1], d[:, 2]])

    def cast_batch(self, rays: np.ndarray) -> np.ndarray:
        """Hit distances (inf: no hit) of rays (..., 6) = origin, unit direction (float32)."""
        return self.scene.cast_rays(self._o3d.core.Tensor(np.ascontiguousarray(rays, np.float32)))[
            "t_hit"
        ].numpy()

    def cast(self, origins: np.ndarray, rotations: np.ndarray, dirs: list[np.ndarray]) -> list[np.ndarray]:
        """True hit ranges [m] (inf: no hit) of many scans at once: origins (k, 3), rotations (k, 3, 3)."""
        rays = []
        for o, R, d in zip(origins, rotations, dirs):
            dw = d @ R.T
            rays.append(np.hstack([np.broadcast_to(o, dw.shape), dw]))
        r = np.concatenate(rays).astype(np.float32)
        t = self.scene.cast_rays(self._o3d.core.Tensor(r))["t_hit"].numpy().astype(np.float64)
        out, k = [], 0
        for d in dirs:
            out.append(t[k : k + len(d)])
            k += len(d)
        return out


class VoxelMap:
    """Accumulated map: the centroid of all points in each voxel of a fixed lattice (edge ``voxel`` [m]).

    Equal to voxel-downsampling every point added so far at once (but incremental); the point
    order is that of the sorted voxel keys, so it is deterministic.
    """

    _B = 21
    _OFF = 1 << 20

    def __init__(self, voxel: float):
        self.voxel = float(voxel)
        self.keys = np.empty(0, np.int64)
        self.sums = np.empty((0, 3))
        self.counts = np.empty(0, np.int64)

    def _key(self, p: np.ndarray) -> np.ndarray:
        q = np.floor(p / self.voxel).astype(np.int64) + self._OFF
        if q.size and (q.min() < 0 or q.max() >= (1 << self._B)):
            raise ConfigError(f"voxel map: points beyond +-{self._OFF * self.voxel:.0f} m of the origin")
        return (q[:, 0] << (2 * self._B)) | (q[:, 1] << self._B) | q[:, 2]

    def add(self, points: np.ndarray) -> None:
        """Add points (n, 3) [m]: sums and counts of the voxels they fall in."""
        if len(points) == 0:
            return
        k = self._key(points)
        order = np.argsort(k, kind="stable")
        ks = k[order]
        starts = np.concatenate([[0], np.flatnonzero(ks[1:] != ks[:-1]) + 1])
        uk = ks[starts]
        s = np.add.reduceat(points[order], starts, axis=0)
        c = np.diff(np.append(starts, len(ks)))
        pos = np.searchsorted(self.keys, uk)
        found = np.zeros(len(uk), bool)
        inb = pos < len(self.keys)
        found[inb] = self.keys[pos[inb]] == uk[inb]
        self.sums[pos[found]] += s[found]
        self.counts[pos[found]] += c[found]
        new = ~found
        if new.any():
            # merge two sorted key lists: insert the new keys before their searchsorted positions
            at = pos[new]
            self.keys = np.insert(self.keys, at, uk[new])
            self.sums = np.insert(self.sums, at, s[new], axis=0)
            self.counts = np.insert(self.counts, at, c[new])

    def __len__(self) -> int:
        return len(self.keys)

    def points(self) -> np.ndarray:
        """Voxel centroids (n, 3) float64 [m]."""
        return self.sums / self.counts[:, None]


@dataclass(frozen=True)
class PoseTrack:
    """Poses on a time grid: t [s] (n,), position (n, 3) [m], roll/pitch/yaw (n, 3) [rad]."""

    t: np.ndarray
    pos: np.ndarray
    rpy: np.ndarray

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interpolated positions (k, 3) and rotations (k, 3, 3) at times t (k,)."""
        t = np.atleast_1d(np.asarray(t, float))
        p = np.column_stack([np.interp(t, self.t, self.pos[:, j]) for j in range(3)])
        yaw = np.interp(t, self.t, np.unwrap(self.rpy[:, 2]))
        r = np.interp(t, self.t, self.rpy[:, 0])
        pt = np.interp(t, self.t, self.rpy[:, 1])
        return p, rotation_rpy(r, pt, yaw)


@dataclass(frozen=True)
class Drift:
    """Localisation error of the SLAM estimate: a drifting offset on a time grid."""

    t: np.ndarray
    dpos: np.ndarray  # (n, 3) [m]
    dang: np.ndarray  # (n, 3) roll, pitch, yaw [rad]

    @classmethod
    def make(
        cls, t0: float, t1: float, params: LidarParams, rng: np.random.Generator, dt: float = 0.05
    ) -> Drift:
        n = int(math.ceil((t1 - t0) / dt)) + 2
        t = t0 + dt * np.arange(n)
        dpos = ou_process(n, dt, params.drift_tau, params.drift_pos, rng)
        dang = ou_process(n, dt, params.drift_tau, np.radians(params.drift_ang_deg), rng)
        # the SLAM map frame is anchored at the first pose: no error there
        dpos -= dpos[0]
        dang -= dang[0]
        return cls(t, dpos, dang)

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, float))
        dp = np.column_stack([np.interp(t, self.t, self.dpos[:, j]) for j in range(3)])
        da = np.column_stack([np.interp(t, self.t, self.dang[:, j]) for j in range(3)])
        return dp, da


def estimated(true_pos: np.ndarray, true_R: np.ndarray, dpos: np.ndarray, dang: np.ndarray):
    """Estimated pose = drift rotation applied on the left of the true pose, plus a position offset."""
    Rd = rotation_rpy(dang[:, 0], dang[:, 1], dang[:, 2])
    return true_pos + dpos, Rd @ true_R


def simulate_map(
    scanner: LidarScanner,
    truth: PoseTrack,
    drift: Drift,
    t_start: float,
    t_end: float,
    rng: np.random.Generator,
    batch: int = 10,
    progress=None,
) -> tuple[list[CloudMap], dict]:
    """Scan from ``t_start`` to ``t_end`` at the sensor rate; publish the accumulated map.

    Returns the CloudMaps (one when ``publish_period`` has passed and the sensor has moved
    ``publish_distance`` since the last one — a SLAM map changes only when the robot moves — and
    one at the end) and statistics.
    ``progress`` is an optional callable(n_scans_done).
    """
    p = scanner.params
    n_scans = int(math.floor((t_end - t_start) * p.rate + 1e-9)) + 1
    times = t_start + np.arange(n_scans) / p.rate
    azimuths = rng.uniform(0.0, 2 * math.pi, n_scans)
    noise_seed = rng.integers(0, 2**63 - 1)
    jit_p = rng.standard_normal((n_scans, 3)) * p.jitter_pos
    jit_a = rng.standard_normal((n_scans, 3)) * math.radians(p.jitter_ang_deg)
    mount = np.asarray(p.mount, float)
    vmap = VoxelMap(p.voxel)
    clouds: list[CloudMap] = []
    next_pub = t_start + p.publish_period
    last_pub_xy = None
    n_raw = 0
    pending: list[np.ndarray] = []
    lo, hi = p.range_m
    hi = min(hi, p.map_max_range)
    n = p.rays_per_scan
    for b0 in range(0, n_scans, batch):
        idx = np.arange(b0, min(b0 + batch, n_scans))
        tb = times[idx]
        pos, R = truth.at(tb)
        Ds = np.stack(
            [scanner.directions(int(i), float(azimuths[i])) for i in idx]
        )  # sensor (= base axes) frame
        rays = np.empty((len(idx), n, 6), np.float32)
        rays[..., :3] = (pos + np.einsum("kij,j->ki", R, mount))[:, None, :]
        rays[..., 3:] = np.matmul(Ds, np.swapaxes(R, 1, 2))
        t = scanner.cast_batch(rays).astype(np.float64)
        noise = np.stack([np.random.default_rng([noise_seed, int(i)]).standard_normal(n) for i in idx])
        tn = t + noise * p.range_sigma
        dp, da = drift.at(tb)
        epos, eR = estimated(pos, R, dp + jit_p[idx], da + jit_a[idx])
        ok = np.isfinite(t) & (tn >= lo) & (tn <= hi)
        z_cull = epos[:, 2] + (eR @ mount)[:, 2] + p.map_max_height  # ceiling culling above the sensor
        for j, i in enumerate(idx):
            ps = mount + tn[j, ok[j], None] * Ds[j, ok[j]]
            sel = ps @ eR[j].T + epos[j]
            sel = sel[sel[:, 2] <= z_cull[j]]
            pending.append(sel)
            n_raw += len(sel)
            if last_pub_xy is None:
                last_pub_xy = pos[j, :2].copy()
            moved = float(np.hypot(*(pos[j, :2] - last_pub_xy)))
            if (times[i] + 1e-9 >= next_pub and moved >= p.publish_distance) or i == n_scans - 1:
                vmap.add(np.concatenate(pending))
                pending = []
                clouds.append(
                    CloudMap(
                        float(times[i]),
                        vmap.points(),
                        "map",
                        {"voxel": p.voxel, "scans": int(i) + 1, "raw_points": n_raw},
                    )
                )
                next_pub = times[i] + p.publish_period
                last_pub_xy = pos[j, :2].copy()
        if progress is not None:
            progress(len(idx))
    return clouds, {"scans": n_scans, "raw_points": n_raw, "map_points": len(vmap)}
