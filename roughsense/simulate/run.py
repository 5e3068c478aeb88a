"""A whole simulated run: terrain -> rover motion -> IMU, poses, commanded speed, LiDAR map.

    >>> run = simulate_run("lunalab", speed=0.3, seed=0)
    >>> paths = write_run(run, "out/sim_lunalab", fmt="ros2")

Everything is derived from ``seed`` through independent NumPy streams (terrain, LiDAR pattern
and noise, localisation drift, IMU), so the same arguments give bit-identical records.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from roughsense.core.records import CloudMap, ImuBatch, Pose, Speed
from roughsense.errors import ConfigError
from roughsense.simulate.lidar import Drift, LidarParams, LidarScanner, estimated, simulate_map
from roughsense.simulate.rover import (
    PathGeom,
    RoverParams,
    imu_output,
    motor_vibration,
    plan_motion,
    simulate_body,
)
from roughsense.simulate.terrain import TERRAINS, CellTruth, Terrain, make_terrain

T0 = 1.7e9  # start time of simulated runs [s since the epoch] (bags carry realistic stamps)


@dataclass
class SimRun:
    """A simulated run: the records the pipeline reads, and the ground truth behind them.

    ``imu`` 200 Hz specific force in the sensor frame; ``poses`` the SLAM estimate of
    map -> base_footprint (~30 Hz); ``speeds`` the commanded forward speed (/cmd_vel, 10 Hz);
    ``clouds`` the accumulated map published every ``LidarParams.publish_period``.
    Truth: ``terrain``, ``truth`` (per-cell roughness / gain / region on the grid lattice),
    ``true_poses`` (n, 7) = t, x, y, z, roll, pitch, yaw at the pose stamps, ``driven_path``
    (x, y) polyline of the part of the path actually driven.
    """

    terrain_name: str
    speed: float
    seed: int
    imu: ImuBatch
    poses: list[Pose]
    speeds: list[Speed]
    clouds: list[CloudMap]
    terrain: Terrain
    truth: CellTruth
    true_poses: np.ndarray
    driven_path: np.ndarray
    rover: RoverParams
    lidar: LidarParams
    meta: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return float(self.imu.t[-1] - self.imu.t[0])


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Quaternions (n, 4) x, y, z, w (w >= 0) of rotation matrices (n, 3, 3)."""
    m = R
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    q = np.empty((len(m), 4))
    w = np.sqrt(np.maximum(0.0, 1.0 + tr)) / 2
    x = np.sqrt(np.maximum(0.0, 1.0 + m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2])) / 2
    y = np.sqrt(np.maximum(0.0, 1.0 - m[:, 0, 0] + m[:, 1, 1] - m[:, 2, 2])) / 2
    z = np.sqrt(np.maximum(0.0, 1.0 - m[:, 0, 0] - m[:, 1, 1] + m[:, 2, 2])) / 2
    q[:, 0] = np.copysign(x, m[:, 2, 1] - m[:, 1, 2])
    q[:, 1] = np.copysign(y, m[:, 0, 2] - m[:, 2, 0])
    q[:, 2] = np.copysign(z, m[:, 1, 0] - m[:, 0, 1])
    q[:, 3] = w
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def simulate_run(
    terrain: str | Terrain = "lunalab",
    speed: float = 0.3,
    seed: int = 0,
    duration: float | None = None,
    lidar_rays: int = 20000,
    progress: bool | None = None,
    max_duration: float = 120.0,
    pose_rate: float = 30.0,
    cmd_rate: float = 10.0,
    rover: RoverParams | None = None,
    lidar: LidarParams | None = None,
    path_length: float = 22.0,
    lidar_enabled: bool = True,
) -> SimRun:
    """Simulate a run at a constant commanded ``speed`` [m/s] along the terrain's path.

    ``terrain``: one of :data:`~roughsense.simulate.terrain.TERRAINS` (built with ``seed``) or a
    :class:`Terrain`. ``duration`` [s] caps the run (default: the whole path, but at most
    ``max_duration``); the rover always comes to rest before the end. ``lidar_rays`` rays per
    0.1 s scan (the MID-360 gives 20 000). ``lidar_enabled=False`` skips the LiDAR (IMU only).
    ``progress``: a bar over the scans on stderr (None: when stderr is a terminal).

    Cost (2 shared cores, 20 000 rays, benchmarks/bench_simulate.py): lunalab / lakeshore at
    0.3 m/s (80 s, 23 m) about 11 s, the mine (every ray returns) about 18 s; ``write_run`` adds
    1-3 s (bags of 80-380 MB: the whole map is republished every 2 s, as RTAB-Map does).
    """
    from roughsense.app import progress as prog

    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and 0.01 <= speed <= 3.0):
        raise ConfigError(f"speed = {speed!r}: expected 0.01 to 3 m/s")
    if duration is not None and not (isinstance(duration, (int, float)) and duration > 0):
        raise ConfigError(f"duration = {duration!r}: expected a number of seconds > 0")
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    rover = rover or RoverParams()
    lidar = lidar or LidarParams(rays_per_scan=int(lidar_rays))  # an explicit LidarParams wins
    kind = terrain if isinstance(terrain, str) else terrain.name
    code = TERRAINS.index(kind) if kind in TERRAINS else 99
    ss = np.random.SeedSequence([int(seed), code, int(round(speed * 1000))])
    rng_lidar, rng_drift, rng_imu, rng_pose = (np.random.default_rng(s) for s in ss.spawn(4))

    t = time.perf_counter()
    terr = make_terrain(terrain, seed=seed, length=path_length) if isinstance(terrain, str) else terrain
    truth = terr.true_roughness()
    timings["terrain"] = time.perf_counter() - t

    t = time.perf_counter()
    path = PathGeom.from_polyline(terr.path)
    cap = max_duration if duration is None else duration
    motion = plan_motion(path.length, speed, rover, t0=T0, max_duration=cap)
    body = simulate_body(terr, path, motion, rover)
    force = body.specific_force + motor_vibration(motion.t, motion.v, rover, rng_imu)
    imu = imu_output(motion.t, force, rover, rng_imu)
    timings["rover_imu"] = time.perf_counter() - t

    t_end = float(motion.t[-1])
    drift = Drift.make(T0, t_end, lidar, rng_drift)
    track = body.pose_track()
    # poses: SLAM estimate at the pose rate
    tp = T0 + np.arange(int(math.floor((t_end - T0) * pose_rate + 1e-9)) + 1) / pose_rate
    ppos, pR = track.at(tp)
    dp, da = drift.at(tp)
    dp = dp + rng_pose.standard_normal(dp.shape) * lidar.jitter_pos
    epos, eR = estimated(ppos, pR, dp, da)
    q = _quat_from_matrix(eR)
    poses = [Pose(float(tp[i]), *map(float, epos[i]), *map(float, q[i])) for i in range(len(tp))]
    yaw = np.interp(tp, track.t, np.unwrap(track.rpy[:, 2]))
    true_poses = np.column_stack(
        [tp, ppos, np.interp(tp, track.t, track.rpy[:, 0]), np.interp(tp, track.t, track.rpy[:, 1]), yaw]
    )
    tc = T0 + np.arange(int(math.floor((t_end - T0) * cmd_rate + 1e-9)) + 1) / cmd_rate
    moving = (tc >= motion.t_move[0]) & (tc < motion.t_move[1])
    speeds = [Speed(float(tc[i]), float(speed) if moving[i] else 0.0) for i in range(len(tc))]

    clouds: list[CloudMap] = []
    stats: dict = {}
    t = time.perf_counter()
    if lidar_enabled:
        scanner = LidarScanner(terr, lidar)
        timings["lidar_scene"] = time.perf_counter() - t
        n_scans = int(math.floor((t_end - T0) * lidar.rate + 1e-9)) + 1
        with prog.bar(total=n_scans, desc=f"simulate {kind} {speed:g} m/s", unit="scan", show=progress) as pb:
            clouds, stats = simulate_map(scanner, track, drift, T0, t_end, rng_lidar, progress=pb.update)
    timings["lidar"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t_all
    sd = np.searchsorted(path.s, motion.length)
    driven = np.column_stack([path.x[: sd + 1], path.y[: sd + 1]])
    meta = {
        "timings_s": timings,
        "lidar_stats": stats,
        "driven_length_m": motion.length,
        "t_move": list(motion.t_move),
        "t0": T0,
        "pose_rate_hz": pose_rate,
        "cmd_rate_hz": cmd_rate,
    }
    return SimRun(
        kind,
        float(speed),
        int(seed),
        imu,
        poses,
        speeds,
        clouds,
        terr,
        truth,
        true_poses,
        driven,
        rover,
        lidar,
        meta,
    )


# --------------------------------------------------------------------------------------------
def truth_description(run: SimRun) -> dict:
    """A small JSON-able description of the run's ground truth (written next to the bag)."""
    tr = run.truth
    per_region = {}
    lab = tr.lookup(run.driven_path[:, 0], run.driven_path[:, 1], "label")
    rough = tr.lookup(run.driven_path[:, 0], run.driven_path[:, 1])
    gain = tr.lookup(run.driven_path[:, 0], run.driven_path[:, 1], "gain")
    for i, name in enumerate(tr.region_names):
        m = lab == i
        if m.any():
            per_region[name] = {
                "path_fraction": round(float(m.mean()), 4),
                "mean_roughness_m": round(float(np.nanmean(rough[m])), 5),
                "mean_gain": round(float(np.nanmean(gain[m])), 4),
            }
    return {
        "terrain": run.terrain_name,
        "speed_mps": run.speed,
        "seed": run.seed,
        "duration_s": round(run.duration, 3),
        "driven_length_m": round(run.meta["driven_length_m"], 3),
        "grid": {
            "resolution_m": tr.resolution,
            "index0": list(tr.index0),
            "shape": list(tr.shape),
            "convention": "cell (kx, ky) covers [kx*res,(kx+1)*res) x [ky*res,(ky+1)*res); "
            "arrays [ky - index0[1], kx - index0[0]]",
        },
        "layers": {
            "roughness": "m, RMSE of the heightfield about its least-squares plane per cell",
            "gain": "-, mean response gain (hidden from the LiDAR)",
            "label": "index into region_names (-1 none)",
            "compliance": "index into compliance_names (0 none, -1 off grid)",
        },
        "region_names": list(tr.region_names),
        "compliance_names": list(tr.compliance_names),
        "regions_on_path": per_region,
        "rover": {f.name: getattr(run.rover, f.name) for f in fields(run.rover)},
        "lidar": {f.name: getattr(run.lidar, f.name) for f in fields(run.lidar)},
        "meta": run.meta,
    }


def write_truth(run: SimRun, outdir: str | os.PathLike) -> dict[str, Path]:
    """Ground truth as ``truth.npz`` (cell layers, heightfield, path, true poses) and ``truth.json``."""
    from roughsense.io import runfolder as rf
    from roughsense.io.atomic import atomic_path, atomic_write_text

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    tr = run.truth
    npz = out / rf.TRUTH_NPZ
    with atomic_path(npz) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(
            fh,
            roughness=tr.roughness,
            gain=tr.gain,
            label=tr.label,
            compliance=tr.compliance,
            count=tr.count,
            resolution=tr.resolution,
            index0=np.array(tr.index0),
            heights=run.terrain.heights.astype(np.float32),
            heights_origin=np.array(run.terrain.origin),
            heights_spacing=run.terrain.spacing,
            gain_field=run.terrain.gain.astype(np.float32),
            path=run.driven_path,
            true_poses=run.true_poses,
            region_names=np.array(tr.region_names),
            compliance_names=np.array(tr.compliance_names),
        )
    js = atomic_write_text(
        out / rf.TRUTH_JSON, json.dumps(truth_description(run), indent=2, default=_json_default)
    )
    return {"truth_npz": npz, "truth_json": js}


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.ndarray, tuple)):
        return list(o)
    raise TypeError(type(o).__name__)


def load_truth(path: str | os.PathLike) -> CellTruth:
    """Read the per-cell truth back from a ``truth.npz`` written by :func:`write_truth`."""
    from roughsense.errors import InputFileError
    from roughsense.io import runfolder as rf

    p = Path(path)
    if p.is_dir():
        p = p / rf.TRUTH_NPZ
    if not p.is_file():
        raise InputFileError(f"{p}: no simulator ground truth ({rf.TRUTH_NPZ}) there")
    try:
        d = np.load(p, allow_pickle=False)
        return CellTruth(
            float(d["resolution"]),
            tuple(int(v) for v in d["index0"]),
            d["roughness"],
            d["gain"],
            d["label"],
            d["compliance"],
            d["count"],
            tuple(str(s) for s in d["region_names"]),
            tuple(str(s) for s in d["compliance_names"]),
        )
    except (KeyError, ValueError, OSError) as e:
        raise InputFileError(f"{p}: not a simulator truth file ({e})") from None


# --------------------------------------------------------------------------------------------
def odom_drift(t0: float = T0, rate_xy: tuple = (0.004, -0.002), rate_yaw: float = 0.0004):
    """A map -> odom transform that grows with time (wheel odometry drifting, corrected by SLAM):
    ``rate_xy`` [m/s], ``rate_yaw`` [rad/s]. Returns a function t [s] -> (tx, ty, tz, qx, qy, qz, qw)."""

    def f(t: float):
        dt = max(0.0, float(t) - t0)
        yaw = rate_yaw * dt
        return (rate_xy[0] * dt, rate_xy[1] * dt, 0.0, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))

    return f


def write_run(
    run: SimRun,
    outdir: str | os.PathLike,
    fmt: str = "ros2",
    cfg=None,
    stationary_seconds: float | None = 20.0,
    overwrite: bool = True,
) -> dict[str, Path]:
    """Write a simulated run: the bag the pipeline reads and the ground truth beside it.

    In ``outdir``: ``run`` (ROS 2 bag folder; ``run.bag`` for ``fmt="ros1"``) with IMU on
    ``cfg.imu_topic``, the map on ``cfg.cloud_topic``, map -> odom -> base_footprint on
    ``cfg.tf_topic`` (map -> odom drifts slowly, see :func:`odom_drift`), odometry on
    ``cfg.odom_topic`` and the commanded speed on ``cfg.cmd_vel_topic``; ``stationary`` (or
    ``stationary.bag``): ``stationary_seconds`` of the wheels spinning in the air at the run's
    speed (IMU + cmd_vel; None or 0 to skip) for finding the rover's own vibration lines;
    ``truth.npz`` and ``truth.json`` (see :func:`write_truth`). ``cfg`` is a
    :class:`~roughsense.config.BagConfig` (default topics). Returns the paths by name.
    """
    from roughsense.config import BagConfig
    from roughsense.errors import ArgumentError
    from roughsense.io import runfolder as rf
    from roughsense.io.bags import WRITE_FORMATS, write_bag
    from roughsense.simulate.rover import simulate_stationary

    if fmt not in WRITE_FORMATS:
        raise ArgumentError(f"bag format {fmt!r}: expected one of {', '.join(WRITE_FORMATS)}")
    cfg = cfg if cfg is not None else BagConfig()
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    t = time.perf_counter()
    records = [run.imu, *run.poses, *run.speeds, *run.clouds]
    paths["bag"] = write_bag(
        out / rf.sim_bag(rf.SIM_BAG, fmt),
        records,
        cfg,
        fmt=fmt,
        overwrite=overwrite,
        odom_drift=odom_drift(run.meta.get("t0", T0)),
        imu_frame="livox_frame",
    )
    if stationary_seconds:
        st = simulate_stationary(
            stationary_seconds, run.speed, run.seed, run.rover, t0=run.meta.get("t0", T0)
        )
        sp = [Speed(float(x), run.speed) for x in np.arange(st.t[0], st.t[-1], 0.1)]
        paths["stationary_bag"] = write_bag(
            out / rf.sim_bag(rf.SIM_STATIONARY_BAG, fmt),
            [st, *sp],
            cfg,
            fmt=fmt,
            overwrite=overwrite,
            imu_frame="livox_frame",
        )
    run.meta.setdefault("timings_s", {})["write_bag"] = time.perf_counter() - t
    paths.update(write_truth(run, out))
    return paths
