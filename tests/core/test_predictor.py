"""The cached local predictor gives exactly what compute_roughness gives on the same window."""

import warnings

import numpy as np
import pytest

from roughsense.config import Config
from roughsense.core.cells import CellCloud
from roughsense.core.grid import GridGeometry, cell_keys
from roughsense.core.kernels.cache import count_below
from roughsense.core.layers import Status
from roughsense.core.predictor import LocalPredictor
from roughsense.core.roughness import compute_roughness
from roughsense.errors import PointCloudError

FIELDS = ("rmse", "v_pc", "n_points", "inlier_ratio", "normal", "slope_deg", "z", "status", "filled")


def terrain(seed=0, size=8.0, n=60_000):
    """A rough patch with a sparse band (coarse-filled cells), rocks and a few high points."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, size, (n, 2))
    keep = (xy[:, 0] < 5.0) | (rng.random(n) < 0.03)  # x > 5 m: ~2 points per cell -> coarse fill
    xy = xy[keep]
    z = 0.2 * np.sin(xy[:, 0] / 1.7) + rng.normal(0, 0.004 + 0.02 * (xy[:, 1] > 4.0), xy.shape[0])
    for cx, cy in rng.uniform(0.5, 7.5, (15, 2)):
        d = np.hypot(xy[:, 0] - cx, xy[:, 1] - cy)
        z += np.where(d < 0.12, 0.1 * np.sqrt(np.maximum(1 - (d / 0.12) ** 2, 0)), 0)
    high = rng.random(z.size) < 0.01
    z[high] += rng.uniform(0.5, 2.0, int(high.sum()))  # some above the 1 m height cut
    return np.c_[xy, z]


def assert_same(a, b):
    assert a.geometry == b.geometry
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def path(n=12, x0=3.0, y0=3.0):
    """Poses one cell apart (0.25 m steps east then north-east)."""
    steps = [(0.25, 0.0)] * (n // 2) + [(0.25, 0.25)] * (n - n // 2)
    x, y, out = x0 + 0.1, y0 + 0.1, []
    for dx, dy in steps:
        out.append((x, y, 0.1 * np.sin(x)))
        x, y = x + dx, y + dy
    return out


@pytest.fixture(scope="module")
def cloud():
    return CellCloud(terrain(), 0.25)


def test_warm_cache_equals_compute_roughness_bit_for_bit(cloud):
    cfg = Config()
    pred = LocalPredictor(cfg)
    pred.set_map(cloud)
    filled_seen = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for x, y, z in path():
            got = pred.predict(x, y, z)
            ref = compute_roughness(cloud, cfg, pose=(x, y, z))
            assert_same(got, ref)
            filled_seen += int(got.filled.sum())
    # the window moved one cell per update: most cells came from the cache
    assert pred.cache.hits > 5 * pred.cache.misses
    assert filled_seen > 100  # coarse-filled cells were part of the comparison
    assert np.isfinite(got.v_pc).mean() > 0.9


def test_cached_fill_cell_and_z_at_coarse_centre(cloud):
    """A filled cell carries its coarse cell's plane height at the coarse cell's centre."""
    cfg = Config()
    pred = LocalPredictor(cfg)
    pred.set_map(cloud)
    r = pred.predict(6.6, 2.1, 0.0)
    f = r.filled
    assert f.sum() > 50
    # every fill cell inside one coarse cell carries the same values
    kx, ky = r.geometry.keys()
    ck = (kx[f] // 4) * 100000 + ky[f] // 4
    for k in np.unique(ck)[:5]:
        vals = r.rmse[f][ck == k]
        assert np.all(vals == vals[0])
    # ground there is 0.2 sin(x / 1.7): the coarse plane's height at its centre follows it
    cx = ((kx[f] // 4) + 0.5) * 1.0
    assert np.nanmax(np.abs(r.z[f] - 0.2 * np.sin(cx / 1.7))) < 0.05


def test_open3d_engine_predictor_matches_its_compute_roughness(cloud):
    cfg = Config()
    pred = LocalPredictor(cfg, engine="open3d")
    pred.set_map(cloud)
    x, y, z = path(2)[1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = pred.predict(x, y, z)
        b = compute_roughness(cloud, cfg, pose=(x, y, z), engine="open3d")
    np.testing.assert_array_equal(a.n_points, b.n_points)
    np.testing.assert_array_equal(a.status, b.status)
    both = np.isfinite(a.rmse) & np.isfinite(b.rmse)
    assert both.mean() > 0.8
    assert np.median(np.abs(a.rmse[both] - b.rmse[both]) / b.rmse[both]) < 0.05


def test_explicit_geometry_and_outside_window(cloud):
    cfg = Config()
    pred = LocalPredictor(cfg)
    assert pred.predict(1.0, 1.0, 0.0) is None  # no map yet
    pred.set_map(cloud)
    geo = GridGeometry(0.25, (-3, 5), (7, 9))  # partly outside the cloud
    a = pred.predict(0.0, 0.0, 0.0, geometry=geo)
    b = compute_roughness(cloud, cfg, pose=(0.0, 0.0, 0.0), geometry=geo)
    assert_same(a, b)
    assert (a.status[:, :3] == Status.EMPTY).all()  # kx < 0: no points
    far = pred.predict(500.0, 500.0, 0.0)
    assert (far.status == Status.EMPTY).all() and not np.isfinite(far.v_pc).any()


def test_nsel_count_by_z_bounds_matches_a_scan():
    """The selection count used as cache key (z bounds shortcut) equals a direct count."""
    pts = terrain(3, size=2.0, n=8000)
    c = CellCloud(pts, 0.25)
    sig, zlo, zhi = c.signatures()
    for zr in (-0.5, 0.0, 0.3, 1.0):
        lim = zr + 1.0
        kx, ky = cell_keys(c.points[:, 0], c.points[:, 1], 0.25)
        lin = (ky - c.geometry.index0[1]) * c.geometry.nx + (kx - c.geometry.index0[0])
        expect = np.bincount(lin[c.points[:, 2] <= lim], minlength=c.geometry.size)
        got = [
            count_below(c.points, c.starts[i], c.starts[i + 1], zlo[i], zhi[i], lim)
            for i in range(c.geometry.size)
        ]
        np.testing.assert_array_equal(got, expect)
    assert (sig[np.diff(c.starts) == 0] == 0).all() and (sig[np.diff(c.starts) > 0] != 0).all()


def test_non_finite_points_rejected():
    pts = terrain(4, size=1.0, n=500)
    pts[7, 2] = np.nan
    with pytest.raises(PointCloudError, match="1 of .* NaN or infinite"):
        CellCloud(pts, 0.25)
