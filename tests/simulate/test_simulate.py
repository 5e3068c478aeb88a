"""Simulator: determinism, ground truth, LiDAR geometry, IMU physics, bag output."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from roughsense.errors import ConfigError
from roughsense.simulate import (
    LidarParams,
    LidarScanner,
    RoverParams,
    Terrain,
    VoxelMap,
    load_truth,
    make_terrain,
    simulate_run,
    simulate_stationary,
    write_run,
)
from roughsense.simulate.rover import G, PathGeom, plan_motion, simulate_body

FS = 200.0


def plane_terrain(a=0.0, b=0.0, size=(12.0, 8.0), spacing=0.05, gain=1.0, heights=None, path=None):
    """A terrain z = a x + b y (or given heights) over x in [-2, size-2], y in [-size/2, size/2]."""
    nx = int(round(size[0] / spacing)) + 1
    ny = int(round(size[1] / spacing)) + 1
    xs = -2.0 + spacing * np.arange(nx)
    ys = -size[1] / 2 + spacing * np.arange(ny)
    X, Y = np.meshgrid(xs, ys)
    h = a * X + b * Y if heights is None else heights
    p = np.column_stack([np.linspace(0, size[0] - 4, 200), np.zeros(200)]) if path is None else path
    return Terrain(
        "plane",
        h,
        (xs[0], ys[0]),
        spacing,
        np.full(h.shape, float(gain)),
        np.zeros(h.shape, np.int16),
        ("plane",),
        p,
    )


def line_amplitude(acc: np.ndarray, f0: float, fs: float = FS) -> float:
    """Amplitude [m/s^2] of the sinusoid(s) near f0, summed over the axes: for x = A sin, the
    Hann-windowed spectrum holds (A/2)^2 N sum(w^2) around f0 (Parseval)."""
    x = acc - acc.mean(0)
    w = np.hanning(len(x))
    X = np.fft.rfft(x * w[:, None], axis=0)
    f = np.fft.rfftfreq(len(x), 1 / fs)
    band = (f > f0 - 1.0) & (f < f0 + 1.0)
    power = (np.abs(X[band]) ** 2).sum()
    return float(2 * np.sqrt(power / (len(x) * (w**2).sum())))


# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_run():
    return simulate_run(
        "lunalab", speed=0.5, seed=3, duration=12.0, lidar_rays=3000, progress=False, path_length=6.0
    )


@pytest.fixture(scope="module")
def lunalab():
    return make_terrain("lunalab", seed=0)


@pytest.fixture(scope="module")
def lunalab_imu(lunalab):
    return simulate_run(lunalab, speed=0.3, seed=0, progress=False, lidar_enabled=False)


def test_same_seed_identical_different_seed_differs(small_run):
    again = simulate_run(
        "lunalab", speed=0.5, seed=3, duration=12.0, lidar_rays=3000, progress=False, path_length=6.0
    )
    assert np.array_equal(small_run.imu.t, again.imu.t)
    assert np.array_equal(small_run.imu.acc, again.imu.acc)
    assert small_run.poses == again.poses and small_run.speeds == again.speeds
    assert len(small_run.clouds) == len(again.clouds) >= 5
    for c1, c2 in zip(small_run.clouds, again.clouds):
        assert c1.t == c2.t and np.array_equal(c1.points, c2.points)
    assert np.array_equal(small_run.terrain.heights, again.terrain.heights)
    other = simulate_run(
        "lunalab", speed=0.5, seed=4, duration=12.0, lidar_rays=3000, progress=False, path_length=6.0
    )
    assert not np.array_equal(other.terrain.heights, small_run.terrain.heights)
    n = min(len(other.imu), len(small_run.imu))
    assert not np.allclose(other.imu.acc[:n], small_run.imu.acc[:n])


def test_true_roughness_matches_per_cell_least_squares(lunalab):
    tr = lunalab.true_roughness(0.25)
    xs, ys = lunalab.xy()
    rng = np.random.default_rng(1)
    ok = np.argwhere(np.isfinite(tr.roughness))
    for r, c in ok[rng.choice(len(ok), 15, replace=False)]:
        kx, ky = c + tr.index0[0], r + tr.index0[1]
        mx = np.floor(xs / 0.25 + 1e-9) == kx
        my = np.floor(ys / 0.25 + 1e-9) == ky
        X, Y = np.meshgrid(xs[mx], ys[my])
        Z = lunalab.heights[np.ix_(my, mx)]
        A = np.column_stack([X.ravel(), Y.ravel(), np.ones(X.size)])
        coef, *_ = np.linalg.lstsq(A, Z.ravel(), rcond=None)
        rmse = np.sqrt(np.mean((Z.ravel() - A @ coef) ** 2))
        assert tr.roughness[r, c] == pytest.approx(rmse, rel=1e-6, abs=1e-9)


def test_true_roughness_of_a_tilted_plane_with_a_sinusoid_is_known():
    # z = 0.1 x + 0.05 y + A sin(2 pi x / 0.25): each 0.25 m cell holds one period of the sine; the
    # plane absorbs the slope and the sine's linear trend (3 A^2 / pi^2 of its variance A^2 / 2), so
    # the residual RMS is A sqrt(1/2 - 3/pi^2) (continuous limit; the exact discrete value below).
    A, sp = 0.01, 0.0125
    xs = np.arange(0, 4 + 1e-9, sp)
    ys = np.arange(0, 2 + 1e-9, sp)
    X, Y = np.meshgrid(xs, ys)
    h = 0.1 * X + 0.05 * Y + A * np.sin(2 * np.pi * X / 0.25)
    t = Terrain(
        "sine",
        h,
        (0.0, 0.0),
        sp,
        np.ones(h.shape),
        np.zeros(h.shape, np.int16),
        ("s",),
        np.array([[0.0, 1.0], [3.0, 1.0]]),
    )
    tr = t.true_roughness(0.25)
    u = sp * np.arange(20)  # the 20 samples of one cell along x
    s = A * np.sin(2 * np.pi * u / 0.25)
    Au = np.column_stack([u, np.ones_like(u)])
    res = s - Au @ np.linalg.lstsq(Au, s, rcond=None)[0]
    expected = np.sqrt(np.mean(res**2))
    inner = tr.roughness[1:-1, 1:-1]
    assert np.nanmax(np.abs(inner - expected)) < 1e-9
    assert expected == pytest.approx(A * math.sqrt(0.5 - 3 / math.pi**2), rel=0.02)


@pytest.mark.parametrize(
    "kind,order",
    [
        ("lunalab", ["smooth regolith", "sparse rocks", "rock field"]),
        ("lakeshore", ["rippled sand", "pebbles", "cobbles", "dense cobbles"]),
        ("mine", ["compacted track", "broken rock", "rubble"]),
    ],
)
def test_true_roughness_ranks_the_designed_regions(kind, order, lunalab):
    t = lunalab if kind == "lunalab" else make_terrain(kind, seed=0)
    tr = t.true_roughness(0.25)
    means = [np.nanmean(tr.roughness[tr.label == t.region_names.index(n)]) for n in order]
    assert all(a < b for a, b in itertools.pairwise(means)), dict(zip(order, means))
    assert means[-1] > 3 * means[0]


def test_compliance_zone_does_not_change_geometry(lunalab):
    tr = lunalab.true_roughness(0.25)
    rock = tr.label == lunalab.region_names.index("rock field")
    dust = tr.compliance == lunalab.compliance_names.index("loose dust (compliant)")
    r_in, r_out = np.nanmean(tr.roughness[rock & dust]), np.nanmean(tr.roughness[rock & ~dust])
    assert r_in == pytest.approx(r_out, rel=0.25)
    assert np.nanmean(tr.gain[rock & dust]) < 0.55 < 0.9 < np.nanmean(tr.gain[rock & ~dust])


# --------------------------------------------------------------------------------------------
def test_lidar_on_a_plane_noise_and_field_of_view():
    a, b = 0.05, -0.03
    terr = plane_terrain(a, b, size=(40.0, 40.0), spacing=0.5)
    sc = LidarScanner(terr, LidarParams(rays_per_scan=20000, range_sigma=0.02))
    o = np.array([[3.0, 1.0, a * 3 + b * 1 + 0.3]])
    R = np.eye(3)[None]
    d = sc.directions(0, 0.3)
    el = np.degrees(np.arcsin(d[:, 2]))
    assert el.min() >= -7.0 and el.max() <= 52.0 and el.min() < -6.9 and el.max() > 51.9
    t = sc.cast(o, R, [d])[0]
    hit = np.isfinite(t)
    # a plane rising towards +x/-y: only downward (or slightly upward) rays hit it
    P = o[0] + t[hit, None] * d[hit]
    assert np.abs(P[:, 2] - (a * P[:, 0] + b * P[:, 1])).max() < 1e-4
    # the lowest ray (-7 deg) meets the plane where 0.3 m of height is used up: per azimuth phi
    # the horizontal range is 0.3 / (tan 7 deg + a cos phi + b sin phi)
    dxy = np.hypot(d[hit, 0], d[hit, 1])
    phi = np.arctan2(d[hit, 1], d[hit, 0])
    r_xy = t[hit] * dxy
    r_min = 0.3 / (math.tan(math.radians(7.0)) + a * np.cos(phi) + b * np.sin(phi))
    assert np.all(r_xy >= r_min - 1e-3)
    assert np.min(r_xy / r_min) < 1.02
    # noisy ranges: a range error e moves z off the plane by e (dz - a dx - b dy)
    noise = np.random.default_rng(0).standard_normal(hit.sum()) * 0.02
    Pn = o[0] + (t[hit] + noise)[:, None] * d[hit]
    dz = Pn[:, 2] - (a * Pn[:, 0] + b * Pn[:, 1])
    k = d[hit, 2] - a * d[hit, 0] - b * d[hit, 1]
    assert np.std(dz / k) == pytest.approx(0.02, rel=0.05)


def test_lidar_ceiling_of_the_mine_is_seen_and_culled_from_the_map():
    mine = make_terrain("mine", seed=0, length=6.0)
    sc = LidarScanner(mine, LidarParams(rays_per_scan=20000))
    x = 2.0
    yc = mine.path[np.argmin(np.abs(mine.path[:, 0] - x)), 1]
    z0 = float(mine.height_at(x, yc)) + 0.3
    d = sc.directions(0)
    t = sc.cast(np.array([[x, yc, z0]]), np.eye(3)[None], [d])[0]
    # inside the tunnel every ray hits something, except those leaving through its open ends
    miss = ~np.isfinite(t)
    assert miss.mean() < 0.1 and np.abs(d[miss, 0]).min() > 0.8
    P = np.array([x, yc, z0]) + t[~miss, None] * d[~miss]
    d = d[~miss]
    # the crown of the tunnel is ~2.7 m above the floor: upward rays end there
    up = d[:, 2] > math.sin(math.radians(45))
    assert np.median(P[up, 2] - z0) == pytest.approx(2.7 - 0.3, abs=0.25)
    # in the published map the ceiling is culled (1.5 m above the sensor) but the walls remain
    run = simulate_run(mine, speed=0.5, seed=0, duration=6.0, lidar_rays=3000, progress=False)
    cloud = run.clouds[-1].points
    ground = mine.height_at(cloud[:, 0], cloud[:, 1])
    assert (cloud[:, 2] - ground).max() < 0.3 + 1.5 + 0.1
    yc_pts = np.interp(cloud[:, 0], mine.path[:, 0], mine.path[:, 1])
    wall = np.abs(cloud[:, 1] - yc_pts) > 1.95
    assert wall.mean() > 0.1 and (cloud[wall, 2] - ground[wall]).max() > 1.0


def test_map_cloud_lies_on_the_terrain(small_run):
    cloud = small_run.clouds[-1].points
    terr = small_run.terrain
    x0, x1, y0, y1 = terr.extent
    inside = (
        (cloud[:, 0] > x0 + 0.1)
        & (cloud[:, 0] < x1 - 0.1)
        & (cloud[:, 1] > y0 + 0.1)
        & (cloud[:, 1] < y1 - 0.1)
    )
    dz = cloud[inside, 2] - terr.height_at(cloud[inside, 0], cloud[inside, 1])
    # range noise 2 cm at grazing incidence, voxel averaging, a drifting pose of a few mm: mm-level on the ground
    assert np.median(np.abs(dz)) < 0.006
    assert np.percentile(np.abs(dz), 95) < 0.03
    assert len(small_run.clouds[-1]) > len(small_run.clouds[0])  # accumulating
    # the map is what voxel-downsampling of all points gives: no two points in one 2 cm voxel
    k = np.floor(cloud / 0.02).astype(np.int64)
    assert len(np.unique(k, axis=0)) == len(cloud)


def test_published_poses_carry_a_small_localisation_error(small_run):
    tp = small_run.true_poses
    est = np.array([[p.x, p.y, p.z, p.yaw] for p in small_run.poses])
    assert np.allclose([p.t for p in small_run.poses], tp[:, 0])
    err_xy = np.hypot(est[:, 0] - tp[:, 1], est[:, 1] - tp[:, 2])
    err_yaw = np.degrees(np.abs(np.angle(np.exp(1j * (est[:, 3] - tp[:, 6])))))
    # drift of a few mm (std 8 mm per axis, anchored at the start) plus 2 mm jitter: not zero, not large
    assert 0.0005 < np.median(err_xy) < 0.03 and err_xy.max() < 0.06
    assert err_yaw.max() < 0.5
    assert np.abs(est[:, 2] - tp[:, 3]).max() < 0.03


def test_voxel_map_equals_batch_centroids():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.1, 0.1, (5000, 3))
    vm = VoxelMap(0.05)
    vm.add(pts[:1700])
    vm.add(pts[1700:3000])
    vm.add(pts[3000:])
    k = np.floor(pts / 0.05).astype(np.int64)
    uk, inv = np.unique(k, axis=0, return_inverse=True)
    cent = (
        np.column_stack([np.bincount(inv.ravel(), pts[:, j]) for j in range(3)])
        / np.bincount(inv.ravel())[:, None]
    )
    got = vm.points()
    order = np.lexsort(np.floor(got / 0.05).astype(np.int64).T[::-1])
    assert len(got) == len(uk)
    assert np.allclose(got[order], cent)


# --------------------------------------------------------------------------------------------
def test_imu_at_rest_on_flat_ground_reads_gravity():
    st = simulate_stationary(10.0, speed=0.0, seed=1)
    assert len(st) == 2000 and np.allclose(np.diff(st.t), 1 / FS, rtol=0, atol=1e-6)
    m = st.acc.mean(0)
    assert m[2] == pytest.approx(9.80665, abs=0.08)
    assert abs(m[0]) < 0.08 and abs(m[1]) < 0.08
    assert st.acc.std(0).max() < 0.04  # white noise 0.02 m/s^2 + bias wander


def test_imu_at_rest_on_a_slope_sees_tilted_gravity():
    terr = plane_terrain(a=0.10)
    path = PathGeom.from_polyline(terr.path)
    p = RoverParams()
    mo = plan_motion(path.length, 0.3, p)
    body = simulate_body(terr, path, mo, p)
    rest = mo.t < p.rest_start - 0.2
    f = body.specific_force[rest].mean(0)
    # climbing a 10 % slope: nose up by atan(0.1); gravity tilts into +x
    assert f[0] == pytest.approx(G * math.sin(math.atan(0.1)), rel=1e-3)
    assert f[2] == pytest.approx(G * math.cos(math.atan(0.1)), rel=1e-3)
    assert body.pitch[rest].mean() == pytest.approx(-math.atan(0.1), rel=1e-3)


def test_motor_line_at_27_5_hz_scales_with_speed():
    amps = {}
    for v in (0.1, 0.3, 0.5):
        st = simulate_stationary(20.0, speed=v, seed=2)
        x = st.acc - st.acc.mean(0)
        f = np.fft.rfftfreq(len(x), 1 / FS)
        P = (np.abs(np.fft.rfft(x * np.hanning(len(x))[:, None], axis=0)) ** 2).sum(1)
        band = f > 5
        assert f[band][np.argmax(P[band])] == pytest.approx(27.5, abs=0.3)
        amps[v] = line_amplitude(st.acc, 27.5)
    assert amps[0.3] / amps[0.1] == pytest.approx(3.0, rel=0.15)
    assert amps[0.5] / amps[0.1] == pytest.approx(5.0, rel=0.15)


def test_moving_run_shows_motor_line_growing_with_speed(lunalab):
    amps = []
    for v in (0.1, 0.5):
        run = simulate_run(lunalab, speed=v, seed=0, duration=30.0, progress=False, lidar_enabled=False)
        t0, t1 = run.meta["t_move"]
        m = (run.imu.t > t0 + 2) & (run.imu.t < t1 - 2)
        acc = run.imu.acc[m]
        f = np.fft.rfftfreq(len(acc), 1 / FS)
        P = (np.abs(np.fft.rfft((acc - acc.mean(0)) * np.hanning(len(acc))[:, None], axis=0)) ** 2).sum(1)
        near = (f > 22) & (f < 33)
        peak = f[near][np.argmax(P[near])]
        assert peak == pytest.approx(27.5, abs=0.5)
        amps.append(line_amplitude(acc, 27.5))
    assert amps[1] > 3 * amps[0]


def _acc_std_where(run, mask_fn):
    """Total vibration sqrt(sum of per-axis variances) [m/s^2] of the IMU samples taken while
    cruising where mask_fn(x, y) holds."""
    tp = run.true_poses
    x = np.interp(run.imu.t, tp[:, 0], tp[:, 1])
    y = np.interp(run.imu.t, tp[:, 0], tp[:, 2])
    t0, t1 = run.meta["t_move"]
    m = mask_fn(x, y) & (run.imu.t > t0 + 1.5) & (run.imu.t < t1)
    assert m.sum() > 400
    return float(np.sqrt(run.imu.acc[m].var(0).sum()))


def test_vibration_is_stronger_over_rough_regions(lunalab, lunalab_imu):
    names = lunalab.region_names
    comp = lunalab.compliance_names
    none = comp.index("none")

    def region(name):
        return lambda x, y: (
            (lunalab.label_at(x, y) == names.index(name)) & (lunalab.compliance_at(x, y) == none)
        )

    smooth = _acc_std_where(lunalab_imu, region("smooth regolith"))
    rocks = _acc_std_where(lunalab_imu, region("rock field"))
    assert rocks > 2.5 * smooth


def test_compliant_zone_damps_vibration_over_the_same_geometry(lunalab, lunalab_imu):
    rock = lunalab.region_names.index("rock field")
    dust = lunalab.compliance_names.index("loose dust (compliant)")
    x_dust = lunalab.path[:, 0][lunalab.compliance_at(lunalab.path[:, 0], lunalab.path[:, 1]) == dust]
    second = x_dust.min() - 2.0  # the second rock field starts ~2 m before the dust

    def stiff(x, y):
        return (lunalab.label_at(x, y) == rock) & (lunalab.compliance_at(x, y) == 0) & (x > second)

    def soft(x, y):
        return (lunalab.label_at(x, y) == rock) & (lunalab.compliance_at(x, y) == dust)

    assert _acc_std_where(lunalab_imu, soft) < 0.7 * _acc_std_where(lunalab_imu, stiff)


def test_same_heights_lower_gain_lower_vibration():
    rng = np.random.default_rng(5)
    from roughsense.simulate.terrain import stamp_rocks

    base = plane_terrain(spacing=0.02)
    h = np.zeros(base.shape)
    n = 900
    stamp_rocks(
        h,
        base.origin,
        base.spacing,
        rng.uniform(-2, 10, n),
        rng.uniform(-1, 1, n),
        rng.uniform(0.02, 0.08, n),
        rng.uniform(0.01, 0.05, n),
        np.ones(n),
        np.zeros(n),
        np.full(n, 0.6),
    )
    out = []
    for g in (1.0, 0.5):
        t = plane_terrain(spacing=0.02, heights=h, gain=g)
        path = PathGeom.from_polyline(t.path)
        p = RoverParams()
        mo = plan_motion(path.length, 0.3, p)
        body = simulate_body(t, path, mo, p)
        m = (mo.t > p.rest_start + 2) & (mo.v > 0.29)
        out.append(body.specific_force[m].std(0))
    ratio = out[1] / out[0]
    # a linear body: halving the small-scale excitation roughly halves the vibration
    assert np.all(ratio < 0.65) and np.all(ratio > 0.35)


# --------------------------------------------------------------------------------------------
def test_write_run_ros2_bag_and_truth(tmp_path, small_run):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    paths = write_run(small_run, tmp_path / "sim", fmt="ros2", stationary_seconds=3.0)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with AnyReader([paths["bag"]], default_typestore=ts) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        assert counts["/livox/imu"] == len(small_run.imu)
        assert counts["/tf"] == len(small_run.poses) == counts["/odom"]
        assert counts["/cmd_vel"] == len(small_run.speeds)
        assert counts["/cloud_map"] == len(small_run.clouds)
        conn = [c for c in r.connections if c.topic == "/livox/imu"]
        for i, (c, t_ns, raw) in enumerate(r.messages(connections=conn)):
            m = r.deserialize(raw, c.msgtype)
            assert m.linear_acceleration.z == pytest.approx(small_run.imu.acc[i, 2])
            assert t_ns == pytest.approx(small_run.imu.t[i] * 1e9, abs=2e3)
            if i == 3:
                break
    with AnyReader([paths["stationary_bag"]], default_typestore=ts) as r:
        assert {c.topic: c.msgcount for c in r.connections}["/livox/imu"] == 600
    truth = load_truth(paths["truth_npz"])
    assert np.array_equal(truth.roughness, small_run.truth.roughness, equal_nan=True)
    desc = json.loads(paths["truth_json"].read_text())
    assert desc["region_names"] == list(small_run.terrain.region_names)
    assert desc["grid"]["index0"] == list(small_run.truth.index0)


@pytest.mark.parametrize("fmt", ["ros1", "ros2-mcap"])
def test_write_run_other_formats(tmp_path, small_run, fmt):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    paths = write_run(small_run, tmp_path / "sim1", fmt=fmt, stationary_seconds=None)
    assert "stationary_bag" not in paths
    if fmt == "ros1":
        assert paths["bag"].suffix == ".bag" and paths["bag"].is_file()
    else:
        assert list(paths["bag"].glob("*.mcap"))
    with AnyReader([paths["bag"]], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        assert {c.topic for c in r.connections} >= {"/livox/imu", "/cloud_map", "/tf", "/cmd_vel"}


def test_bad_arguments_raise_config_errors():
    with pytest.raises(ConfigError, match="terrain"):
        make_terrain("moon")
    with pytest.raises(ConfigError, match="speed"):
        simulate_run("lunalab", speed=0.0)
    with pytest.raises(ConfigError, match="rays_per_scan"):
        LidarParams(rays_per_scan=0)
    with pytest.raises(ConfigError, match="format"):
        write_run(None, "/nonexistent", fmt="zip")
