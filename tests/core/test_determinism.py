"""Same input and seed -> bit-identical maps, whatever the order in which cells were computed or
cached: whole map vs windows in random order vs cached re-use after re-ingesting the same cloud
and after ingesting a cloud where only some cells changed."""

import warnings

import numpy as np
import pytest

from roughsense.config import Config
from roughsense.core.cells import CellCloud
from roughsense.core.grid import GridGeometry
from roughsense.core.predictor import LocalPredictor
from roughsense.core.roughness import compute_roughness
from tests.core.test_predictor import terrain

# No coarse fill, and no point more than 1 m above its cell's lowest point nor above the rover's
# z = 0 + 1 m: the whole-map cut (relative to each cell's lowest point) and the window cut
# (relative to the rover) then select the same points, so both modes must give the same bits.
CFG = Config().replace(grid={"fill_from_coarse": False})


def flat_terrain(seed=0, size=6.0, n=40_000):
    pts = terrain(seed, size, n)
    pts[:, 2] = np.minimum(pts[:, 2], 0.5)  # nothing above the cut in either mode
    return pts


def windows_in_random_order(pred, rng, n=25, size=6.0, z=0.0):
    """Predict n windows at random poses; return {(kx, ky): (rmse, z, inlier, normal, n)}."""
    seen = {}
    for x, y in rng.uniform(0.0, size, (n, 2)):
        r = pred.predict(x, y, z)
        kx, ky = r.geometry.keys()
        for i in zip(*np.nonzero(np.isfinite(r.rmse))):
            key = (int(kx[i]), int(ky[i]))
            val = (r.rmse[i], r.z[i], r.inlier_ratio[i], tuple(r.normal[i]), int(r.n_points[i]))
            if key in seen:
                assert seen[key] == val  # the same cell from two windows: same bits
            seen[key] = val
    return seen


def check_against_whole(seen, whole):
    g = whole.geometry
    assert len(seen) > 200
    for (kx, ky), (rmse, z, inl, normal, n) in seen.items():
        r, c = ky - g.index0[1], kx - g.index0[0]
        if 0 <= r < g.ny and 0 <= c < g.nx:
            assert whole.rmse[r, c] == rmse and whole.z[r, c] == z and whole.inlier_ratio[r, c] == inl
            assert tuple(whole.normal[r, c]) == normal and whole.n_points[r, c] == n


def test_whole_map_equals_windows_in_random_order():
    pts = flat_terrain()
    whole = compute_roughness(pts, CFG)
    pred = LocalPredictor(CFG)
    pred.set_map(pts)
    seen = windows_in_random_order(pred, np.random.default_rng(1), z=0.0)
    check_against_whole(seen, whole)
    # and a second predictor visiting in another order agrees with the first
    pred2 = LocalPredictor(CFG)
    pred2.set_map(pts)
    seen2 = windows_in_random_order(pred2, np.random.default_rng(2), z=0.0)
    common = seen.keys() & seen2.keys()
    assert len(common) > 100 and all(seen[k] == seen2[k] for k in common)


def test_reingest_same_cloud_reuses_cache_bit_identical():
    pts = terrain(5)
    cfg = Config()
    pred = LocalPredictor(cfg)
    pred.set_map(pts)
    poses = [(3.1, 3.1, 0.0), (3.35, 3.1, 0.0), (3.6, 3.35, 0.0)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        first = [pred.predict(*p) for p in poses]
        pred.set_map(pts.copy())  # a new message with the same cloud
        m0 = pred.cache.misses
        again = [pred.predict(*p) for p in poses]
    assert pred.cache.misses == m0  # everything came from the cache
    for a, b in zip(first, again):
        for f in ("rmse", "z", "inlier_ratio", "normal", "n_points", "status", "filled"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_partially_changed_cloud_recomputes_only_changed_cells_bit_identical():
    pts = terrain(6)
    cfg = Config()
    pred = LocalPredictor(cfg)
    pred.set_map(pts)
    pose = (3.1, 3.1, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pred.predict(*pose)
        # the next message: a block of 2 x 2 cells got new points (a new scan), the map also grew
        rng = np.random.default_rng(7)
        new = np.c_[rng.uniform(2.5, 3.0, (400, 2)), rng.normal(0, 0.01, 400)]
        grown = np.r_[pts, new, [[-4.0, 9.0, 0.0]]]
        pred.set_map(grown)
        m0 = pred.cache.misses
        got = pred.predict(*pose)
        fresh = compute_roughness(CellCloud(grown, 0.25), cfg, pose=pose)
    refit = pred.cache.misses - m0
    assert 4 <= refit <= 8  # the 4 changed fine cells (+ coarse fill cells around them)
    for f in ("rmse", "z", "inlier_ratio", "normal", "n_points", "status", "filled"):
        np.testing.assert_array_equal(getattr(got, f), getattr(fresh, f))


def test_rover_height_change_recomputes_cells_whose_selection_changed():
    pts = terrain(8)
    cfg = Config()
    pred = LocalPredictor(cfg)
    pred.set_map(pts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pred.predict(3.1, 3.1, 0.0)
        m0 = pred.cache.misses
        got = pred.predict(3.1, 3.1, 0.7)  # higher rover: some high points now pass the cut
        fresh = compute_roughness(CellCloud(pts, 0.25), cfg, pose=(3.1, 3.1, 0.7))
    assert pred.cache.misses > m0
    np.testing.assert_array_equal(got.rmse, fresh.rmse)
    np.testing.assert_array_equal(got.n_points, fresh.n_points)


@pytest.mark.parametrize("chunk", [7, 1000])
def test_whole_map_independent_of_chunking(chunk):
    pts = flat_terrain(9, size=4.0, n=20_000)
    cloud = CellCloud(pts, 0.25)
    whole = compute_roughness(cloud, CFG)
    from roughsense.core.roughness import fit_chunked, get_engine

    seen = []
    fits = fit_chunked(
        get_engine("batched"),
        cloud,
        cloud.ranges(cloud.geometry),
        0.0,
        True,
        CFG,
        progress=seen.append,
        chunk_cells=chunk,
    )
    assert sum(seen) == len(pts) and len(seen) == -(-cloud.geometry.size // chunk)
    np.testing.assert_array_equal(fits.rmse.reshape(whole.geometry.shape), whole.rmse)
    np.testing.assert_array_equal(fits.z.reshape(whole.geometry.shape), whole.z)
    assert GridGeometry.from_points(pts, 0.25) == whole.geometry


def test_threads_give_identical_bits():
    """The multi-threaded whole-map kernel computes every cell with the same routine and generator."""
    import numpy as np

    from roughsense.config import Config
    from roughsense.core.cells import CellCloud
    from roughsense.core.roughness import fit_batched

    rng = np.random.default_rng(3)
    n = 200_000
    xy = rng.uniform(0, 20, (n, 2))
    pts = np.c_[xy, rng.normal(0, 0.01, n) + 0.05 * np.sin(xy[:, 0])]
    cloud = CellCloud(pts, 0.25)
    ranges = cloud.ranges(cloud.geometry)
    C = ranges[0].shape[0] - 1
    one = fit_batched(cloud, ranges, np.zeros(C), True, Config())
    two = fit_batched(cloud, ranges, np.zeros(C), True, Config().replace(roughness={"threads": 2}))
    assert C > 4000
    for f in ("rmse", "n_points", "inlier_ratio", "normal", "z", "status"):
        np.testing.assert_array_equal(getattr(one, f), getattr(two, f))
