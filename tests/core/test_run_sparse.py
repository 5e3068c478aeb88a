"""Issue 14 item 2 for ``roughsense run`` / live: the predictor's cell index and the estimator's
global cost map follow the occupied cells, not the bounding rectangle. A far point makes the
predictor's cloud a BlockedCloud (points sorted by block, a dense tile of the blocks around the
window), a drive whose rectangle passes the budget makes the global map block-sparse; both give
the dense path's values bit for bit, and their arrays are sized by blocks (asserted, not timed)."""

from __future__ import annotations

import numpy as np
import pytest

import roughsense.core.cells as cells
import roughsense.core.estimator as estimator
from roughsense.app.pipeline import run_records
from roughsense.config import Config
from roughsense.core.blocks import BlockCostMap
from roughsense.core.cells import BLOCK_CELLS, BlockedCloud, CellCloud
from roughsense.core.predictor import LocalPredictor
from roughsense.core.records import CloudMap, ImuBatch, Pose, Speed
from tests.synth import make_map, make_run


def _drive(pred: LocalPredictor, path) -> list[dict]:
    return [pred.predict(x, y, 0.0).layers() for x, y in path]


def _same(a: list[dict], b: list[dict]) -> None:
    for la, lb in zip(a, b, strict=True):
        for k in la:
            assert np.array_equal(la[k], lb[k], equal_nan=True), k


PATH = [(x, 0.1 + 0.05 * np.sin(x)) for x in np.arange(-0.5, 9.5, 0.35)]


def test_far_point_blocked_cloud_same_windows(monkeypatch):
    """One point 600 m away (diagonal): the rectangle has 5.8M cells (refused before, ~800 MB
    dense); the blocked cloud holds 5 blocks and a tile of at most 2 x 2 blocks, and every window
    equals the dense prediction of the map without that point."""
    pts = make_map(0, 10.0)
    far = np.vstack([[[600.0, 600.0, 0.0]], pts])
    pred = LocalPredictor(Config())
    pred.set_map(far)
    assert isinstance(pred.cloud, BlockedCloud)
    assert (
        pred.cloud.geometry.size > 5_000_000 and pred.cloud.n_blocks <= 5
    )  # 4 for the 10 m map, 1 for the far point
    got = _drive(pred, PATH)
    ref = LocalPredictor(Config())
    ref.set_map(pts)
    assert isinstance(ref.cloud, CellCloud)
    _same(_drive(ref, PATH), got)
    # memory follows blocks: the fit cache rows and the tile are at most 2 x 2 blocks
    tile_cells = 4 * BLOCK_CELLS**2
    assert pred.cache.fine[1].size <= tile_cells
    assert pred.cloud._tile is not None and pred.cloud._tile.starts.size <= tile_cells + 1
    assert len(pred.cloud) == len(far)


def test_blocked_equals_dense_with_a_new_map(monkeypatch):
    """With the dense budget forced down, a cloud the dense path takes (a point 150 m away) gives
    the same windows blocked, before and after a new map (the cache carried over)."""
    pts = np.vstack([[[150.0, 150.0, 0.0]], make_map(1, 10.0)])
    half = pts[: len(pts) * 3 // 4]

    def run():
        p = LocalPredictor(Config())
        p.set_map(pts)
        out = _drive(p, PATH)
        p.set_map(half)
        return type(p.cloud), out + _drive(p, PATH[::2])

    kind_d, dense = run()
    monkeypatch.setattr(cells, "RUN_FLOOR_CELLS", 0)
    kind_b, blocked = run()
    assert kind_d is CellCloud and kind_b is BlockedCloud
    _same(dense, blocked)


def test_far_point_1e30_never_allocates():
    """A bit-flipped coordinate is refused by the cell index with the usual one-line error (the bag
    replay drops it first: bag.max_extent), never binned over a rectangle."""
    from roughsense.errors import PointCloudError

    pts = np.vstack([make_map(0, 4.0), [[1e30, 2.0, 0.0]]])
    with pytest.raises(PointCloudError, match="beyond"):
        LocalPredictor(Config()).set_map(pts)


@pytest.fixture(scope="module")
def long_run():
    return make_run(seed=1, length=26.0, speed=1.0)  # past the dense map's 20 m growth margin


def test_sparse_global_map_identical(long_run):
    """The global map forced block-sparse from the first growth on: the same layers on every
    cell, the same update and prediction logs as the dense map."""
    cfg = Config()
    dense = run_records(long_run, cfg)
    mp = pytest.MonkeyPatch()
    mp.setattr(estimator, "MAX_DENSE_MAP_CELLS", 0)
    try:
        sparse = run_records(long_run, cfg)
    finally:
        mp.undo()
    assert not dense.estimator.sparse and sparse.estimator.sparse
    cd, bs = dense.costmap, sparse.costmap
    assert isinstance(bs, BlockCostMap)
    ro = bs.read(cd.geometry)
    for n in cd.names:
        assert np.array_equal(cd[n], ro[n], equal_nan=True), n
    cols = [c for c in dense.updates.columns if not c.endswith("_us")]
    assert dense.updates[cols].equals(sparse.updates[cols])
    assert dense.predictions.equals(sparse.predictions)
    assert sparse.summary()["cells_known"] == dense.summary()["cells_known"]
    c1, c2 = dense.cells, sparse.cells
    assert np.array_equal(c1[["kx", "ky"]].to_numpy(), c2[["kx", "ky"]].to_numpy())


def _diagonal_run(length: float, speed: float = 1.0, seed: int = 4):
    """A drive along the 45-degree diagonal over a 3 m strip of points (map at the start)."""
    rng = np.random.default_rng(seed)
    n = int(length * 3.0 * 60)
    s = rng.uniform(-1.0, length + 1.0, n)
    w = rng.uniform(-1.5, 1.5, n)
    c = np.sqrt(0.5)
    pts = np.c_[c * (s - w), c * (s + w), rng.normal(0.0, 0.01, n)]
    recs: list = [CloudMap(0.0, pts)]
    dur = length / speed
    for t in np.arange(0.0, dur, 0.05):
        d = speed * t
        recs.append(Speed(t, speed))
        recs.append(Pose(t, c * d, c * d, 0.0))
        ts = t + np.arange(10) / 200.0
        recs.append(ImuBatch(ts, rng.normal(0.0, 0.3, (10, 3)) + (0.0, 0.0, 9.81)))
    return recs


def test_long_diagonal_drive_memory_follows_cells(monkeypatch):
    """A 100 m diagonal drive (budgets scaled down with it): the dense rectangle of the map would
    be ~ (70 m / 0.25 m)^2 cells; the blocks hold a band along the path, a few times the cells the
    windows covered; the predictor's cloud is blocked, its cache a tile."""
    monkeypatch.setattr(estimator, "MAX_DENSE_MAP_CELLS", 20_000)
    monkeypatch.setattr(cells, "RUN_FLOOR_CELLS", 20_000)
    monkeypatch.setattr(cells, "RUN_CELLS_PER_POINT", 1)
    res = run_records(_diagonal_run(100.0), Config())
    est = res.estimator
    assert est.sparse and isinstance(est.predictor.cloud, BlockedCloud)
    bcm = res.costmap
    rect = bcm.geometry.size
    side = 100.0 / 0.25 * np.sqrt(0.5)
    assert rect >= side**2  # the rectangle of the drive
    reach = est._reach
    band = np.hypot(side, side) * (2 * reach + 1)  # cells within reach of the path
    assert bcm.stored_cells <= 4 * band and bcm.stored_cells < rect / 3
    assert est.predictor.cache.fine[1].size <= 4 * BLOCK_CELLS**2
    assert res.summary()["cells_known"] > 0.5 * np.hypot(side, side) * 21
