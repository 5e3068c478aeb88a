"""Per-cell RANSAC plane RMSE (paper Eq. 1) against hand-computed values and an independent engine."""

import warnings

import numpy as np
import pytest

from roughsense.config import Config
from roughsense.core.cells import CellCloud
from roughsense.core.grid import GridGeometry
from roughsense.core.layers import Status
from roughsense.core.roughness import compute_roughness
from roughsense.errors import PointCloudError
from tests.conftest import noisy_plane

CFG = Config()


def rot_y(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])


def test_noisy_plane_rmse_equals_sigma_in_every_cell():
    sigma = 0.01
    pts = noisy_plane(1000, 4.0, sigma, seed=1)
    r = compute_roughness(pts, CFG)
    assert r.stats["known"] == r.stats["cells"] == 256
    rel = np.abs(r.rmse - sigma) / sigma
    assert rel.max() < 0.10
    assert np.median(r.rmse) == pytest.approx(sigma, rel=0.02)
    np.testing.assert_allclose(r.v_pc, np.clip(r.rmse / CFG.roughness.pc_max, 0, 1))


def test_slope_independence_30_degrees():
    sigma = 0.01
    pts = noisy_plane(1000, 4.0, sigma, seed=2)
    flat = compute_roughness(pts, CFG)
    tilted = compute_roughness(pts @ rot_y(30).T, CFG)
    interior = tilted.n_points > 500  # cells cut by the rotated map's edge hold fewer points
    assert np.abs(tilted.rmse[interior] - sigma).max() / sigma < 0.10
    assert np.median(tilted.rmse[interior]) == pytest.approx(np.median(flat.rmse), rel=0.03)
    assert np.median(tilted.slope_deg[interior]) == pytest.approx(30.0, abs=0.5)
    assert np.median(flat.slope_deg) < 1.0


def test_rock_cell_rougher_than_flat():
    pts = noisy_plane(400, 2.0, 0.005, seed=3)
    # a 12 cm high rock (spherical cap) in the cell centred at (1.125, 1.125)
    d = np.hypot(pts[:, 0] - 1.125, pts[:, 1] - 1.125)
    pts[:, 2] += np.where(d < 0.09, np.sqrt(np.maximum(0.09**2 - d**2, 0)) * 0.12 / 0.09, 0.0)
    r = compute_roughness(pts, CFG)
    row, col = r.geometry.index_of(1.125, 1.125)
    rock = r.rmse[int(row), int(col)]
    flat = np.delete(r.rmse.ravel(), int(row) * r.geometry.nx + int(col))
    assert rock > 2.0 * flat.max()
    assert r.inlier_ratio[int(row), int(col)] < 0.95


def test_sparse_cells_unknown_or_flagged_fill():
    pts = noisy_plane(50, 2.0, 0.005, seed=4)
    # empty the cell at key (2, 2) except 5 points
    kx = np.floor(pts[:, 0] / 0.25)
    ky = np.floor(pts[:, 1] / 0.25)
    in_cell = np.flatnonzero((kx == 2) & (ky == 2))
    pts = np.delete(pts, in_cell[5:], axis=0)
    nofill = compute_roughness(pts, CFG.replace(grid={"fill_from_coarse": False}))
    assert np.isnan(nofill.rmse[2, 2]) and nofill.status[2, 2] == Status.SPARSE
    assert nofill.n_points[2, 2] == 5
    assert np.isfinite(nofill.rmse).sum() == 63
    fill = compute_roughness(pts, CFG)
    assert fill.filled[2, 2] and np.isfinite(fill.v_pc[2, 2])
    assert fill.filled.sum() == 1
    # the filled value is the plane RMSE of the 1 m coarse cell holding it: ~ sigma
    assert fill.rmse[2, 2] == pytest.approx(0.005, rel=0.15)


def _hand_cloud():
    """3x3-cell window around (0.1, 0.1, 0) at 0.25 m, 4 points per cell on z = 0, plus extras."""
    pts = []
    for kx in (-1, 0, 1):
        for ky in (-1, 0, 1):
            for dx, dy in ((0.05, 0.05), (0.2, 0.05), (0.05, 0.2), (0.2, 0.2)):
                pts.append((kx * 0.25 + dx, ky * 0.25 + dy, 0.0))
    pts += [(0.1, 0.1, 1.5), (0.12, 0.1, 1.0000001), (0.1, 0.12, 1.0), (0.13, 0.13, 0.99)]  # centre cell
    pts += [(0.6, 0.1, 0.0), (-0.3, 0.1, 0.0), (0.1, 0.55, 0.0)]  # outside the window
    return np.array(pts)


def test_window_crop_and_height_cut_hand_checked():
    cfg = CFG.replace(grid={"window": 0.75, "min_points": 3, "fill_from_coarse": False})
    cloud = CellCloud(_hand_cloud(), 0.25)
    r = compute_roughness(cloud, cfg, pose=(0.1, 0.1, 0.0))
    assert r.geometry == GridGeometry(0.25, (-1, -1), (3, 3))
    expect = np.full((3, 3), 4)
    expect[1, 1] = 6  # 4 + z = 1.0 (at the cut, kept) + z = 0.99; 1.5 and 1.0000001 dropped
    np.testing.assert_array_equal(r.n_points, expect)
    # the outside points are exactly the ones not in the window
    assert len(cloud.points_in(r.geometry)) == 9 * 4 + 4
    # rover higher up: the cut moves with it
    r2 = compute_roughness(cloud, cfg, pose=(0.1, 0.1, 0.6))
    assert r2.n_points[1, 1] == 8


def test_engines_agree_on_rough_map():
    rng = np.random.default_rng(5)
    n = 120_000
    xy = rng.uniform(0, 6, (n, 2))
    z = 0.05 * np.sin(1.3 * xy[:, 0]) * np.cos(0.7 * xy[:, 1])
    z += rng.normal(0, 1, n) * (0.004 + 0.02 * (xy[:, 0] > 3))  # smooth half, rough half
    for cx, cy in rng.uniform(0.3, 5.7, (40, 2)):  # rocks
        d = np.hypot(xy[:, 0] - cx, xy[:, 1] - cy)
        z += np.where(d < 0.1, 0.08 * np.sqrt(np.maximum(1 - (d / 0.1) ** 2, 0)), 0)
    pts = np.c_[xy, z]
    a = compute_roughness(pts, CFG, engine="batched")
    b = compute_roughness(pts, CFG, engine="open3d")
    both = np.isfinite(a.rmse) & np.isfinite(b.rmse)
    assert both.sum() > 0.95 * a.rmse.size
    rel = np.abs(a.rmse[both] - b.rmse[both]) / b.rmse[both]
    assert np.median(rel) <= 0.05
    # and they rank the cells the same way
    assert np.corrcoef(a.rmse[both], b.rmse[both])[0, 1] > 0.95


def test_large_coordinates_no_precision_loss():
    pts = noisy_plane(300, 3.0, 0.01, seed=6)
    near = compute_roughness(pts, CFG)
    far = compute_roughness(pts + np.array([500_000.0, 5_000_000.0, 250.0]), CFG)
    np.testing.assert_allclose(far.rmse, near.rmse, rtol=1e-6)
    # float32 storage of the same coordinates would destroy it: spacing at 5e6 is 0.5 m
    assert np.spacing(np.float32(5e6)) == 0.5


def test_degenerate_collinear_cell_unknown_with_warning():
    pts = noisy_plane(50, 1.0, 0.005, seed=7)
    keep = ~((pts[:, 0] < 0.25) & (pts[:, 1] < 0.25))
    line = np.c_[np.linspace(0.01, 0.24, 30), np.linspace(0.01, 0.24, 30), np.zeros(30)]
    with pytest.warns(UserWarning, match="degenerate"):
        r = compute_roughness(np.r_[pts[keep], line], CFG.replace(grid={"fill_from_coarse": False}))
    assert r.status[0, 0] == Status.DEGENERATE and np.isnan(r.rmse[0, 0])
    assert np.isfinite(r.rmse[1:, 1:]).all()


def test_order_independent_bit_identical():
    pts = noisy_plane(200, 4.0, 0.02, seed=8)
    cloud = CellCloud(pts, 0.25)
    whole = compute_roughness(cloud, CFG)
    win = compute_roughness(cloud, CFG, pose=(2.0, 2.0, 0.0))
    both = GridGeometry(0.25, (0, 0), (16, 16))  # whole map: keys 0..15; window: keys -2..18
    assert whole.geometry == both and win.geometry.contains_grid(both)
    a = whole.rmse[whole.geometry.slices_of(both)]
    b = win.rmse[win.geometry.slices_of(both)]
    # the same cells computed in different batches (whole map vs window): identical bits
    np.testing.assert_array_equal(a, b)
    again = compute_roughness(CellCloud(pts, 0.25), CFG)
    np.testing.assert_array_equal(again.rmse, whole.rmse)


def test_all_points_outside_window():
    with pytest.raises(PointCloudError, match="no point"):
        compute_roughness(noisy_plane(20, 1.0, 0.01), CFG, pose=(100.0, 100.0, 0.0))


def test_empty_cloud():
    with pytest.raises(PointCloudError, match="empty"):
        compute_roughness(np.empty((0, 3)), CFG)


def test_no_warning_on_clean_map():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        compute_roughness(noisy_plane(30, 1.0, 0.01), CFG)


def test_engine_registry_is_the_config_choice_and_unknown_names_are_argument_errors():
    import dataclasses

    from roughsense.config import RoughnessConfig
    from roughsense.core.roughness import ENGINES, get_engine
    from roughsense.errors import ArgumentError

    (field,) = [f for f in dataclasses.fields(RoughnessConfig) if f.name == "engine"]
    assert tuple(field.metadata["choices"]) == tuple(ENGINES)
    with pytest.raises(ArgumentError, match="unknown roughness engine 'ransac'.*batched, open3d"):
        get_engine("ransac")
