"""Block-sparse whole maps (issue 14 item 2): the same cell values as the dense map, memory (the
arrays held) sized by the occupied cells, the far point's cell where it should be."""

from __future__ import annotations

import numpy as np
import pytest

from roughsense.config import Config
from roughsense.core.blocks import (
    SPARSE_FLOOR_CELLS,
    block_edge,
    compute_block_roughness,
    occupied_cells,
    pair_ids,
)
from roughsense.core.cells import dense_fits
from roughsense.core.grid import GridGeometry, cell_keys
from roughsense.core.layers import Status
from roughsense.core.roughness import compute_roughness
from roughsense.errors import CostMapError
from tests.conftest import noisy_plane

CFG = Config()


def _two_patches() -> np.ndarray:
    """A dense patch, a sparser one (cells filled from coarse cells) and a lone point: both fit
    dense, so the sparse map can be checked against the dense one cell by cell."""
    a = noisy_plane(12, 12.0, 0.03, seed=3)
    b = noisy_plane(3, 6.0, 0.05, seed=4) + [25.0, -7.3, 0.5]
    return np.vstack([a, b, [[61.2, 70.1, 0.0]]])


@pytest.mark.parametrize("block", [None, 4, 8, 64])
def test_sparse_equals_dense_cell_by_cell(block):
    pts = _two_patches()
    dense = compute_roughness(pts, CFG)
    sparse = compute_block_roughness(pts, CFG, block_cells=block)
    assert sparse.geometry == dense.geometry
    cm = sparse.read()
    for name, a in dense.layers().items():
        np.testing.assert_array_equal(cm[name], a, err_msg=name)  # bit for bit, NaN where NaN
    for k in ("cells", "known", "ok", "filled", "empty", "sparse", "degenerate"):
        assert sparse.meta[k] == dense.stats[k], k
    assert dense.stats["filled"] > 0 and dense.stats["known"] > 0  # the coarse fill is exercised


def test_far_point_cell_and_sizes_follow_the_occupied_cells():
    base = noisy_plane(20, 8.0, 0.02, seed=3)  # 20,480 points, 32 x 32 cells
    far = np.array([[1000.3, 999.9, 0.2]])
    pts = np.vstack([base, far])
    g = GridGeometry.from_points(pts, 0.25)
    assert g.shape == (4000, 4002) and not dense_fits(g, len(pts))
    bcm = compute_block_roughness(pts, CFG)
    assert bcm.geometry == g and bcm.block_cells == 256
    # two blocks: the map's (keys 0..31 inside block (0, 0)) and the far point's
    assert sorted(bcm.blocks) == [(0, 0), (15, 15)]
    assert bcm.points == {(0, 0): 20480, (15, 15): 1}
    for cm in bcm.blocks.values():
        for a in cm.layers.values():
            assert a.size <= 256 * 256
    assert bcm.stored_cells == bcm.blocks[(0, 0)].geometry.size + bcm.blocks[(15, 15)].geometry.size
    assert bcm.nbytes == 11 * 4 * bcm.stored_cells  # 11 float32 layers, nothing for the rectangle
    # the far point's cell: key (4001, 3999), one point, too few for a plane
    cm = bcm.read(bbox=(1000.0, 999.5, 1000.6, 1000.2))
    r, c = cm.geometry.index_of(np.array([1000.3]), np.array([999.9]))
    assert cm["n_points"][r[0], c[0]] == 1 and cm["status"][r[0], c[0]] == Status.SPARSE
    assert np.isnan(cm["v_pc"][r[0], c[0]])
    assert int(np.nansum(cm["n_points"])) == 1
    # and the map's cells are the dense map of the map alone
    ref = compute_roughness(base, CFG)
    sub = bcm.read(geometry=ref.geometry)
    np.testing.assert_array_equal(sub["v_pc"], ref.layers()["v_pc"])
    s = bcm.summary()
    assert s["known"] == ref.stats["known"] and s["blocks"] == 2 and s["cells"] == g.size


def test_scattered_points_get_small_blocks():
    rng = np.random.default_rng(7)
    xy = rng.uniform(-2000.0, 2000.0, (3000, 2))
    kx, ky = cell_keys(xy[:, 0], xy[:, 1], 0.25)
    ux, uy = occupied_cells(kx, ky)
    assert ux.size == 3000
    e = block_edge(ux, uy, 4)
    nb = np.unique(np.c_[ux // e, uy // e], axis=0).shape[0]
    assert nb * e * e <= max(SPARSE_FLOOR_CELLS, 16 * 3000)
    assert e < 256 and e % 4 == 0
    e2 = 2 * e  # the next larger edge would not have fitted
    nb2 = np.unique(np.c_[ux // e2, uy // e2], axis=0).shape[0]
    assert nb2 * e2 * e2 > max(SPARSE_FLOOR_CELLS, 16 * 3000)


def test_pair_ids_row_major_and_wide_keys():
    a = np.array([3, 1, 3, -5, 1], np.int64)
    b = np.array([0, 0, 0, 2, -1], np.int64)
    ids, ua, ub = pair_ids(a, b)
    assert list(zip(ua.tolist(), ub.tolist(), strict=True)) == [(1, -1), (1, 0), (3, 0), (-5, 2)]
    assert ids.tolist() == [2, 1, 2, 3, 0]
    # keys too far apart for one 62-bit key: the sort of pairs gives the same answer
    big = np.array([0, 2**40, 0, -(2**40)], np.int64)
    ids, ua, ub = pair_ids(big, big)
    assert ua.tolist() == [-(2**40), 0, 2**40] and ids.tolist() == [1, 2, 1, 0]


def test_dense_layer_access_is_a_clear_error():
    bcm = compute_block_roughness(_two_patches(), CFG, block_cells=8)
    with pytest.raises(CostMapError, match="block-sparse"):
        bcm["v_pc"]
    with pytest.raises(CostMapError, match="more than"):
        bcm.read(max_cells=100)


@pytest.mark.parametrize(("x", "res"), [(1e30, 0.25), (1.5e8, 1000.0), (-3e9, 0.25)])
def test_cell_cloud_refuses_a_non_earth_coordinate(x, res):
    """A coordinate beyond 1e8 m is refused in one line before any cell id is computed (at a
    coarse resolution its rectangle would look small while its keys overflow)."""
    from roughsense.core.cells import CellCloud
    from roughsense.errors import PointCloudError

    pts = np.vstack([noisy_plane(2, 2.0, 0.01, seed=1), [[1.0, x, 0.0]]])
    with pytest.raises(PointCloudError, match=r"1 of \d+ points have an x or y beyond ±1e\+08 m") as e:
        CellCloud(pts, res)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(
    ("value", "bad"),
    [
        (0.0, False),
        (1e8, False),
        (-1e8, False),
        (1.0000001e8, True),
        (-2e8, True),
        (np.nan, True),
        (np.inf, True),
    ],
)
def test_implausible_mask_equals_the_elementwise_rule(value, bad):
    """The shortcut (min / max) and the element-wise mask agree: one coordinate set to ``value``."""
    from roughsense.core.cells import MAX_COORD_M, all_plausible, implausible

    pts = np.random.default_rng(0).uniform(-50, 50, (1000, 3))
    pts[317, 1] = value
    ref = ~(np.abs(pts) <= MAX_COORD_M).all(axis=1)
    np.testing.assert_array_equal(implausible(pts), ref)
    assert all_plausible(pts) is (not bad)
    assert implausible(pts).sum() == int(bad) and (not bad or implausible(pts)[317])
