"""A small, fast, seeded synthetic run for estimator / pipeline tests (no raycasting): a map whose
roughness varies along x, a rover driving along +x at constant speed, and an IMU whose vibration
is a known linear function of the map's roughness (so the RLS has a known answer)."""

from __future__ import annotations

import numpy as np

from roughsense.core.records import CloudMap, ImuBatch, Pose, Speed


def roughness_sigma(x):
    """Terrain noise sigma [m] as a function of x: smooth, rough, medium bands."""
    return np.where(x < 3.0, 0.005, np.where(x < 6.0, 0.03, 0.015))


def make_map(seed=0, length=10.0, width=3.0, density=400.0):
    rng = np.random.default_rng(seed)
    n = int(length * width * density)
    xy = np.c_[rng.uniform(-1.0, length, n), rng.uniform(-width / 2, width / 2, n)]
    z = rng.normal(0.0, 1.0, n) * roughness_sigma(xy[:, 0])
    return np.c_[xy, z]


def make_run(
    seed=0,
    speed=0.3,
    length=9.0,
    imu_rate=200.0,
    pose_rate=20.0,
    gain=0.6,
    offset=0.1,
    imu_max=5.0,
    pc_max=0.05,
    t0=100.0,
    n_clouds=2,
):
    """Records in time order. The IMU vibration is chosen so that V_imu ~ gain * V_pc + offset."""
    rng = np.random.default_rng(seed + 1)
    pts = make_map(seed, length + 1.0)
    dur = length / speed
    t_imu = t0 + np.arange(0.0, dur, 1.0 / imu_rate)
    x = (t_imu - t0) * speed
    v_pc = np.clip(roughness_sigma(x) / pc_max, 0, 1)
    target_raw = (gain * v_pc + offset) * imu_max  # V_imu_hat wanted [1/s]
    amp = target_raw * speed  # std of |acc| = target * v
    acc = np.zeros((t_imu.size, 3))
    acc[:, 2] = 9.81 + rng.normal(0.0, 1.0, t_imu.size) * amp
    acc[:, 0] = rng.normal(0.0, 0.01, t_imu.size)
    acc[:, 1] = rng.normal(0.0, 0.01, t_imu.size)
    recs = []
    t_cloud = [t0 + 0.01 + k * dur / n_clouds for k in range(n_clouds)]
    t_pose = t0 + np.arange(0.0, dur, 1.0 / pose_rate)
    events = [(tc, 0, i) for i, tc in enumerate(t_cloud)]
    events += [(tp, 1, i) for i, tp in enumerate(t_pose)]
    events += [(tp, 2, i) for i, tp in enumerate(t_pose[::2])]
    chunk = int(imu_rate / pose_rate)
    events += [(t_imu[i], 3, i) for i in range(0, t_imu.size, chunk)]
    events.sort(key=lambda e: (e[0], e[1]))
    for t, kind, i in events:
        if kind == 0:
            recs.append(CloudMap(t, pts))
        elif kind == 1:
            recs.append(Pose(t, (t - t0) * speed, 0.05, 0.0))
        elif kind == 2:
            recs.append(Speed(t, speed))
        else:
            recs.append(ImuBatch(t_imu[i : i + chunk], acc[i : i + chunk]))
    return recs
